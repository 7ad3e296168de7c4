//! Helpers and fixtures shared by the integration tests (each test crate uses some of them).
#![allow(dead_code)]

pub mod fixture;

use std::path::Path;
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

/// `n` standard normal draws of seed `salt` (the initialisation stream), each times `scale`:
/// the random inputs of the kernel and gradient checks.
pub fn normals(n: usize, salt: u64, scale: f32) -> Vec<f32> {
    let key = iterdiayn_gpu::rng::RngKey::new(salt, iterdiayn_gpu::rng::Stream::Init);
    (0..n as u64).map(|i| iterdiayn_gpu::rng::normal(key, i) * scale).collect()
}

/// `a` is `b` within `tol`·max(1, |b|) elementwise (`a` from the backend under test).
pub fn assert_close(what: &str, a: &[f32], b: &[f32], tol: f32) {
    assert_eq!(a.len(), b.len(), "{what}: lengths");
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        assert!((x - y).abs() <= tol * y.abs().max(1.0), "{what}[{i}]: {x} against {y}");
    }
}

/// A JSON array of numbers.
pub fn floats(v: &serde_json::Value) -> Vec<f64> {
    v.as_array().expect("an array").iter().map(|x| x.as_f64().expect("a number")).collect()
}

/// The CLI binary under test.
pub const BIN: &str = env!("CARGO_BIN_EXE_iterdiayn-gpu");

/// The CLI run with `args`, its output collected.
pub fn run<S: AsRef<std::ffi::OsStr>>(args: &[S]) -> Output {
    Command::new(BIN).args(args).env("NO_COLOR", "1").output().expect("the binary runs")
}

/// Panics with the run's stderr unless it succeeded.
pub fn ok(o: &Output) {
    assert!(o.status.success(), "failed: {}", String::from_utf8_lossy(&o.stderr));
}

/// A text file, or a panic naming it.
pub fn read(p: impl AsRef<Path>) -> String {
    let p = p.as_ref();
    std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// A CSV file's rows after its header, split at commas.
pub fn csv_rows(p: impl AsRef<Path>) -> Vec<Vec<String>> {
    read(p).lines().skip(1).map(|l| l.split(',').map(String::from).collect()).collect()
}

/// `defaults` (flag, value pairs and words) with `extra` appended, a flag given in `extra`
/// replacing its default.
pub fn with_overrides<'a>(mut defaults: Vec<&'a str>, extra: &[&'a str]) -> Vec<&'a str> {
    for flag in extra.iter().filter(|a| a.starts_with("--")) {
        if let Some(i) = defaults.iter().position(|a| a == flag) {
            defaults.drain(i..i + 2);
        }
    }
    defaults.extend_from_slice(extra);
    defaults
}

/// `train` of a small, fast mountain-car run into `out`: 3 copies on one thread, 6 rounds of at
/// most 25 steps, hidden 16, batch 16, 3 of 5 skills; `extra` overrides or adds flags.
pub fn tiny_args(out: &Path, extra: &[&str]) -> Vec<String> {
    let out = out.to_str().expect("a UTF-8 path");
    let args = vec![
        "train",
        "--env",
        "mountain-car",
        "--envs",
        "3",
        "--episodes",
        "6",
        "--max-episode-steps",
        "25",
        "--hidden",
        "16",
        "--batch",
        "16",
        "--skills",
        "3",
        "--max-skills",
        "5",
        // One thread steps the copies: tiny runs gain nothing from a pool, and the tests run
        // two at a time on two cores.
        "--env-threads",
        "1",
        "--out",
        out,
    ];
    with_overrides(args, extra).into_iter().map(String::from).collect()
}

/// The tiny run of [`tiny_args`], trained.
pub fn tiny(out: &Path, extra: &[&str]) -> Output {
    run(&tiny_args(out, extra))
}

/// The events of `dir`'s log.jsonl called `name`.
pub fn events(dir: &Path, name: &str) -> usize {
    let needle = format!("\"event\":\"{name}\"");
    std::fs::read_to_string(dir.join("log.jsonl")).map_or(0, |l| l.lines().filter(|l| l.contains(&needle)).count())
}

/// Wait until `dir` has logged `count` events `name` (or the child has exited).
pub fn wait_for(child: &mut Child, dir: &Path, name: &str, count: usize) {
    let started = Instant::now();
    while events(dir, name) < count {
        if child.try_wait().unwrap().is_some() {
            return;
        }
        assert!(started.elapsed() < Duration::from_secs(300), "no {name} event {count} in five minutes");
        std::thread::sleep(Duration::from_millis(2));
    }
}

/// The CLI started with `args`, its stderr collected.
pub fn spawn(args: &[String]) -> Child {
    Command::new(BIN).args(args).stdout(Stdio::null()).stderr(Stdio::piped()).spawn().expect("the binary runs")
}

/// Send `sig` to `child`.
pub fn signal(child: &Child, sig: i32) {
    // SAFETY: kill(2) on our own child's pid.
    assert_eq!(unsafe { libc::kill(child.id() as i32, sig) }, 0);
}

/// The run folders `a` and `b` hold the same `files`, byte for byte.
pub fn assert_same_files(a: &Path, b: &Path, files: &[&str], what: &str) {
    for name in files {
        let (x, y) = (std::fs::read(a.join(name)), std::fs::read(b.join(name)));
        let (x, y) = (
            x.unwrap_or_else(|e| panic!("{}: {e}", a.join(name).display())),
            y.unwrap_or_else(|e| panic!("{}: {e}", b.join(name).display())),
        );
        assert!(x == y, "{what}: {name} differs ({} and {} bytes)", x.len(), y.len());
    }
}
