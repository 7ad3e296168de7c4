//! With the `mujoco` feature, give the binary and the tests a run path to MuJoCo's library
//! (envs/mujoco_run_path.rs), so `iterdiayn-gpu` starts without LD_LIBRARY_PATH wherever it is
//! copied with the library. And record the commit the program is built from, and whether the
//! files that build it differ from that commit, for each run's record of what made it
//! (`provenance.toml`).
use std::process::Command;

include!("envs/mujoco_run_path.rs");

/// The files whose contents make the program: a change to any of them makes the build dirty.
const BUILT_FROM: &[&str] = &[
    "src",
    "shaders",
    "envs/src",
    "envs/box2d",
    "envs/build.rs",
    "envs/mujoco_run_path.rs",
    "envs/Cargo.toml",
    "Cargo.toml",
    "Cargo.lock",
    "build.rs",
];

fn git(args: &[&str]) -> Option<String> {
    // GIT_OPTIONAL_LOCKS=0: `git status` must not refresh the index, whose change would make the
    // next build run this script again.
    let out = Command::new("git").args(args).env("GIT_OPTIONAL_LOCKS", "0").output().ok()?;
    out.status.success().then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
}

fn main() {
    mujoco_run_path();
    let commit = git(&["rev-parse", "HEAD"]).filter(|c| !c.is_empty());
    let dirty = commit.as_ref().and_then(|_| {
        let mut args = vec!["status", "--porcelain", "--untracked-files=no", "--"];
        args.extend(BUILT_FROM);
        git(&args).map(|s| !s.is_empty())
    });
    println!("cargo::rustc-env=ITERDIAYN_COMMIT={}", commit.as_deref().unwrap_or("unknown"));
    println!("cargo::rustc-env=ITERDIAYN_DIRTY={}", dirty.map_or("unknown", |d| if d { "true" } else { "false" }));
    // A new commit moves HEAD or the branch it names; an edit changes the files themselves.
    if let Some(dir) = git(&["rev-parse", "--git-dir"]) {
        println!("cargo::rerun-if-changed={dir}/HEAD");
        if let Some(branch) = git(&["symbolic-ref", "-q", "HEAD"]) {
            let common = git(&["rev-parse", "--git-common-dir"]).unwrap_or(dir.clone());
            println!("cargo::rerun-if-changed={common}/{branch}");
            println!("cargo::rerun-if-changed={common}/packed-refs");
        }
    }
    for path in BUILT_FROM {
        println!("cargo::rerun-if-changed={path}");
    }
}
