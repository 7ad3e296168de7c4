// The run path that lets a binary built with the `mujoco` feature find MuJoCo's shared library
// without LD_LIBRARY_PATH and without naming the checkout it was built in: every entry is relative
// to the binary itself ($ORIGIN), so a checkout that moves with its target folder still works, and
// a binary copied or installed elsewhere finds the library beside it or in `../lib/iterdiayn-gpu`
// (`bash scripts/setup-mujoco.sh --install PREFIX` puts it in PREFIX/lib/iterdiayn-gpu). Included
// by the build scripts of both crates of the workspace.

/// `to` relative to `from` (both absolute), as `..` steps and names.
fn relative(from: &std::path::Path, to: &std::path::Path) -> std::path::PathBuf {
    let (from, to): (Vec<_>, Vec<_>) = (from.components().collect(), to.components().collect());
    let common = from.iter().zip(&to).take_while(|(a, b)| a == b).count();
    let mut out = std::path::PathBuf::new();
    for _ in common..from.len() {
        out.push("..");
    }
    for part in &to[common..] {
        out.push(part);
    }
    out
}

/// Print the linker arguments of the run path, for the package whose build script this is.
fn mujoco_run_path() {
    println!("cargo::rerun-if-env-changed=MUJOCO_DYNAMIC_LINK_DIR");
    if std::env::var_os("CARGO_FEATURE_MUJOCO").is_none() {
        return;
    }
    let mut entries = vec!["$ORIGIN".to_string(), "$ORIGIN/../lib/iterdiayn-gpu".to_string()];
    // The profile folder (target/release) holds the binaries; its deps/ the test binaries.
    let out = std::path::PathBuf::from(std::env::var("OUT_DIR").expect("cargo sets OUT_DIR"));
    let profile = out.ancestors().nth(3).map(std::path::Path::to_path_buf);
    if let (Some(profile), Ok(dir)) = (profile, std::env::var("MUJOCO_DYNAMIC_LINK_DIR")) {
        let rel = relative(&profile, std::path::Path::new(&dir));
        entries.push(format!("$ORIGIN/{}", rel.display()));
        entries.push(format!("$ORIGIN/../{}", rel.display()));
    }
    println!("cargo::rustc-link-arg=-Wl,-rpath,{}", entries.join(":"));
}
