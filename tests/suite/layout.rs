//! The crate's modules in the order its data flows: `lib.rs` lists them from the commands down
//! to the backend and the helpers under everything, and no module uses one listed above it.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

/// The modules `lib.rs` lists, in its order.
fn modules(src: &Path) -> Vec<String> {
    let lib = std::fs::read_to_string(src.join("lib.rs")).unwrap();
    lib.lines().filter_map(|l| l.strip_prefix("pub mod ")?.strip_suffix(';').map(String::from)).collect()
}

/// Every source file of `module`: `src/<module>.rs`, or every file under `src/<module>/`.
fn files(src: &Path, module: &str) -> Vec<PathBuf> {
    let single = src.join(format!("{module}.rs"));
    if single.exists() {
        return vec![single];
    }
    let mut out = Vec::new();
    let mut folders = vec![src.join(module)];
    while let Some(folder) = folders.pop() {
        for entry in std::fs::read_dir(&folder).unwrap_or_else(|e| panic!("{}: {e}", folder.display())) {
            let path = entry.unwrap().path();
            if path.is_dir() {
                folders.push(path);
            } else if path.extension().is_some_and(|e| e == "rs") {
                out.push(path);
            }
        }
    }
    out
}

/// The top-level names a source text reaches through `crate::`, grouped imports included.
fn crate_paths(text: &str) -> BTreeSet<String> {
    let ident = |s: &str| s.chars().take_while(|c| c.is_alphanumeric() || *c == '_').collect::<String>();
    let mut names = BTreeSet::new();
    for (at, _) in text.match_indices("crate::") {
        let rest = &text[at + "crate::".len()..];
        if let Some(group) = rest.strip_prefix('{') {
            // Top-level members of the group: the name after each comma outside nested braces,
            // up to the brace that closes the group.
            let mut depth = 0;
            let mut start = true;
            for (i, c) in group.char_indices() {
                match c {
                    '{' => depth += 1,
                    '}' if depth == 0 => break,
                    '}' => depth -= 1,
                    ',' if depth == 0 => start = true,
                    c if start && !c.is_whitespace() => {
                        names.insert(ident(&group[i..]));
                        start = false;
                    }
                    _ => {}
                }
            }
        } else {
            names.insert(ident(rest));
        }
    }
    names
}

#[test]
fn no_module_uses_one_listed_above_it() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let order = modules(&src);
    assert!(order.len() > 10 && order[0] == "commands" && order.contains(&"backend".to_string()), "{order:?}");
    let mut upward = Vec::new();
    for (i, module) in order.iter().enumerate() {
        for file in files(&src, module) {
            let text = std::fs::read_to_string(&file).unwrap();
            for name in crate_paths(&text) {
                if order.iter().position(|m| *m == name).is_some_and(|j| j < i) {
                    upward.push(format!("{} ({module}) uses crate::{name}, listed above it", file.display()));
                }
            }
        }
    }
    assert!(upward.is_empty(), "{upward:#?}");
}

#[test]
fn the_path_reader_sees_grouped_and_nested_imports() {
    let names = crate_paths("use crate::{config::{A, B}, rng, error::Result};\nlet x = crate::cores();");
    assert_eq!(names.into_iter().collect::<Vec<_>>(), ["config", "cores", "error", "rng"]);
}
