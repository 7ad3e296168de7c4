//! With the `mujoco` feature, give this crate's test binaries a run path to MuJoCo's library
//! (mujoco_run_path.rs), so they start without LD_LIBRARY_PATH. With the `box2d` feature, compile
//! pybox2d's copy of Box2D (fetched by scripts/setup-box2d.sh) and the walker's C shim.
include!("mujoco_run_path.rs");

fn main() {
    mujoco_run_path();
    #[cfg(feature = "box2d")]
    box2d::build();
}

#[cfg(feature = "box2d")]
mod box2d {
    use std::path::{Path, PathBuf};

    /// Where scripts/setup-box2d.sh puts the source: `.box2d` at the workspace's root, or the
    /// folder `IDG_BOX2D_SOURCE` names (the one holding `Box2D/Box2D.h`).
    fn source_root() -> PathBuf {
        println!("cargo::rerun-if-env-changed=IDG_BOX2D_SOURCE");
        match std::env::var_os("IDG_BOX2D_SOURCE") {
            Some(dir) => PathBuf::from(dir),
            None => Path::new(env!("CARGO_MANIFEST_DIR")).join("../.box2d"),
        }
    }

    fn sources(dir: &Path, out: &mut Vec<PathBuf>) {
        for entry in std::fs::read_dir(dir).expect("read Box2D's source folder") {
            let path = entry.expect("read Box2D's source folder").path();
            if path.is_dir() {
                sources(&path, out);
            } else if path.extension().is_some_and(|e| e == "cpp") {
                out.push(path);
            }
        }
    }

    pub fn build() {
        let root = source_root();
        let box2d = root.join("Box2D");
        if !box2d.join("Box2D.h").is_file() {
            panic!("the box2d feature needs Box2D's source in {}: run scripts/setup-box2d.sh first", box2d.display());
        }
        let mut files = Vec::new();
        sources(&box2d, &mut files);
        files.sort();
        println!("cargo::rerun-if-changed={}", box2d.display());
        println!("cargo::rerun-if-changed=box2d");
        cc::Build::new()
            .cpp(true)
            .include(&root)
            .include("box2d/include")
            // As Python builds pybox2d's extension (and no contraction into fused multiply-adds,
            // which would round differently).
            .flag("-fwrapv")
            .flag("-ffp-contract=off")
            .define("NDEBUG", None)
            .warnings(false)
            .files(&files)
            .file("box2d/walker.cpp")
            .compile("iterdiayn_box2d");
    }
}
