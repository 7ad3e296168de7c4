//! Damaged and hostile files: each reader (config, plan, checkpoint, metrics, actions) given
//! random damage never panics and never changes a file of the run; `replay.bin` is checked
//! against its checksum; links, devices and pipes where a run's files belong are refused.

use std::collections::BTreeMap;
use std::os::unix::fs::FileTypeExt;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};

use iterdiayn_gpu::backend::CpuBackend;
use iterdiayn_gpu::commands::rollout::read_actions;
use iterdiayn_gpu::config::TrainConfig;
use iterdiayn_gpu::grid::Grid;
use iterdiayn_gpu::results::plot::read_curves;
use iterdiayn_gpu::run::checkpoint;

use crate::common::{ok, read, run, tiny};

/// SplitMix64: the damage's random numbers, one stream per case so a failure names its case.
struct Damage(u64);

impl Damage {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }

    /// `bytes` damaged one of six ways: bits flipped, cut short, bytes inserted, a span
    /// repeated, a span overwritten with printable junk, or two lines swapped.
    fn apply(&mut self, bytes: &[u8]) -> Vec<u8> {
        let mut b = bytes.to_vec();
        let at = self.below(b.len());
        match self.below(6) {
            0 => {
                for _ in 0..1 + self.below(4) {
                    let i = self.below(b.len());
                    b[i] ^= 1 << self.below(8);
                }
            }
            1 => b.truncate(at),
            2 => {
                let junk: Vec<u8> = (0..1 + self.below(16)).map(|_| self.next() as u8).collect();
                b.splice(at..at, junk);
            }
            3 => {
                let end = (at + 1 + self.below(64)).min(b.len());
                let span = b[at..end].to_vec();
                b.splice(at..at, span);
            }
            4 => {
                let end = (at + 1 + self.below(12)).min(b.len());
                let junk = b" ,.=\"[]-0123456789eEnaNinf\n";
                for byte in &mut b[at..end] {
                    *byte = junk[self.below(junk.len())];
                }
            }
            _ => {
                let text = String::from_utf8_lossy(&b).into_owned();
                let mut lines: Vec<&str> = text.lines().collect();
                if lines.len() > 1 {
                    let (i, j) = (self.below(lines.len()), self.below(lines.len()));
                    lines.swap(i, j);
                }
                b = lines.join("\n").into_bytes();
            }
        }
        b
    }
}

/// Every file of `dir` (one level down too, for runs side by side) with its bytes.
fn snapshot(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    let mut files = BTreeMap::new();
    for entry in std::fs::read_dir(dir).unwrap().flatten() {
        let path = entry.path();
        if path.is_dir() {
            files.extend(snapshot(&path));
        } else {
            files.insert(path.clone(), std::fs::read(&path).unwrap());
        }
    }
    files
}

/// A finished tiny run, trained once for all the tests of this file that only read it.
fn trained_run() -> &'static Path {
    static RUN: std::sync::OnceLock<tempfile::TempDir> = std::sync::OnceLock::new();
    RUN.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        ok(&tiny(&dir.path().join("run"), &[]));
        dir
    })
    .path()
    .join("run")
    .leak()
}

/// The trained run's files copied into `to`.
fn copy_trained_run_into(to: &Path) {
    for f in std::fs::read_dir(trained_run()).unwrap().flatten() {
        std::fs::copy(f.path(), to.join(f.file_name())).unwrap();
    }
}

/// A copy of the trained run in a folder of its own, to damage.
fn copy_of_trained_run() -> tempfile::TempDir {
    let copy = tempfile::tempdir().unwrap();
    copy_trained_run_into(copy.path());
    copy
}

/// `cases` random damages of `file` in a copy of the run: `reader` on the damaged copy never
/// panics, and leaves every file of the copy as it was.
fn never_panics(file: &str, cases: u64, reader: impl Fn(&Path) -> bool) {
    let clean = trained_run();
    let original = std::fs::read(clean.join(file)).unwrap();
    let copy = copy_of_trained_run();
    let mut refused = 0;
    for case in 0..cases {
        let damaged = Damage(case ^ 0x5eed).apply(&original);
        std::fs::write(copy.path().join(file), &damaged).unwrap();
        let before = snapshot(copy.path());
        let read = catch_unwind(AssertUnwindSafe(|| reader(copy.path())));
        let Ok(accepted) = read else { panic!("{file}, damage case {case}: the reader panicked") };
        refused += u64::from(!accepted);
        assert!(before == snapshot(copy.path()), "{file}, damage case {case}: the reader changed the run's files");
    }
    // Random damage is seen far more often than not: the property holds on real refusals.
    assert!(refused * 2 > cases, "{file}: only {refused} of {cases} damages refused");
}

/// Whether `read` accepted its file; a refusal must be one line (a TOML parser's message runs
/// over several where the file breaks off inside an array or a table).
fn one_sentence<T>(read: iterdiayn_gpu::error::Result<T>) -> bool {
    match read {
        Ok(_) => true,
        Err(e) => {
            let text = e.to_string();
            assert!(!text.trim().contains('\n'), "a refusal of more than one line: {text:?}");
            false
        }
    }
}

#[test]
fn damaged_configs_never_panic() {
    never_panics("config.toml", 400, |dir| one_sentence(TrainConfig::load(&dir.join("config.toml"))));
}

#[test]
fn damaged_checkpoints_never_panic() {
    let be = CpuBackend::<f32>::new();
    never_panics("checkpoint.json", 150, |dir| checkpoint::load(&be, dir).is_ok());
    never_panics("checkpoint.safetensors", 150, |dir| checkpoint::load(&be, dir).is_ok());
}

#[test]
fn damaged_metrics_never_panic() {
    // A flipped digit still reads as a number: metrics are not checksummed, so only about half
    // the damages can be seen; the property asserted is no panic and no change.
    let clean = trained_run();
    let original = std::fs::read(clean.join("metrics.csv")).unwrap();
    let copy = tempfile::tempdir().unwrap();
    for name in ["config.toml", "provenance.toml"] {
        std::fs::copy(clean.join(name), copy.path().join(name)).unwrap();
    }
    for case in 0..400u64 {
        let damaged = Damage(case ^ 0xc5f).apply(&original);
        std::fs::write(copy.path().join("metrics.csv"), &damaged).unwrap();
        let before = snapshot(copy.path());
        assert!(catch_unwind(|| read_curves(copy.path())).is_ok(), "metrics damage case {case}: panicked");
        assert!(before == snapshot(copy.path()), "metrics damage case {case}: changed the run's files");
    }
}

#[test]
fn damaged_plans_and_actions_never_panic() {
    let plan = std::fs::read(Path::new(env!("CARGO_MANIFEST_DIR")).join("paper/hopper.toml")).unwrap();
    let actions: Vec<u8> = (0..40).flat_map(|i| format!("{:.3}\n", (i as f32 * 0.37).sin()).into_bytes()).collect();
    let dir = tempfile::tempdir().unwrap();
    let base = TrainConfig::default();
    let (plan_path, actions_path) = (dir.path().join("plan.toml"), dir.path().join("actions.csv"));
    let (mut plans_refused, mut actions_refused) = (0, 0);
    for case in 0..400u64 {
        std::fs::write(&plan_path, Damage(case).apply(&plan)).unwrap();
        std::fs::write(&actions_path, Damage(case).apply(&actions)).unwrap();
        let before = snapshot(dir.path());
        let plan_read = catch_unwind(|| one_sentence(Grid::from_plan(&plan_path, &base, &[], 1)));
        let actions_read = catch_unwind(|| read_actions(&actions_path, 1).is_ok());
        let (Ok(p), Ok(a)) = (plan_read, actions_read) else { panic!("damage case {case}: a reader panicked") };
        (plans_refused, actions_refused) = (plans_refused + u32::from(!p), actions_refused + u32::from(!a));
        assert!(before == snapshot(dir.path()), "damage case {case}: a reader changed a file");
    }
    // Both readers do refuse: a swapped line of actions is still actions, so fewer are seen.
    assert!(plans_refused > 200 && actions_refused > 100, "refused {plans_refused} plans, {actions_refused} actions");
}

/// `train --resume` of a damaged copy of a stopped run: it trains on or is refused with a
/// sentence (exit 1 or 2), and a refusal leaves every file as it was.
#[test]
fn a_damaged_run_resumes_or_is_refused_leaving_it_as_it_was() {
    let names = ["checkpoint.json", "checkpoint.safetensors", "replay.bin", "metrics.csv", "schedule.csv"];
    let mut refused = 0;
    for case in 0..15u64 {
        let copy = copy_of_trained_run();
        let name = names[case as usize % names.len()];
        let path = copy.path().join(name);
        std::fs::write(&path, Damage(case ^ 0x7e5).apply(&std::fs::read(&path).unwrap())).unwrap();
        let before = snapshot(copy.path());
        let o = run(&["train", "--resume", copy.path().to_str().unwrap(), "--episodes", "8"]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!err.contains("panicked"), "{name}, case {case}: {err}");
        match o.status.code() {
            Some(0) => {}
            Some(1 | 2) => {
                refused += 1;
                assert!(before == snapshot(copy.path()), "{name}, case {case}: a refused resume changed the run");
            }
            other => panic!("{name}, case {case}: exit {other:?}: {err}"),
        }
    }
    assert!(refused >= 8, "only {refused} of 15 damaged runs refused");
}

#[test]
fn a_changed_transition_in_replay_bin_is_refused() {
    let copy = copy_of_trained_run();
    let path = copy.path().join("replay.bin");
    let mut bytes = std::fs::read(&path).unwrap();
    // The lowest bit of the last row's last value: the file still reads, the value is finite.
    let last = bytes.len() - 4;
    bytes[last] ^= 1;
    std::fs::write(&path, &bytes).unwrap();
    let before = snapshot(copy.path());
    let o = run(&["train", "--resume", copy.path().to_str().unwrap(), "--episodes", "8"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("replay.bin does not match its checksum"), "{err}");
    assert!(before == snapshot(copy.path()), "a refused resume changed the run");
}

/// `replay.bin` cut inside its header, or removed: refused in the run's own words (the reader's
/// "failed to fill whole buffer", or the system's "os error 2", had been the whole sentence).
#[test]
fn a_replay_file_cut_inside_its_header_or_removed_is_refused_as_such() {
    for (case, cut) in [("emptied", Some(0)), ("cut inside its header", Some(10)), ("removed", None)] {
        let copy = copy_of_trained_run();
        let path = copy.path().join("replay.bin");
        match cut {
            Some(len) => std::fs::write(&path, &std::fs::read(&path).unwrap()[..len]).unwrap(),
            None => std::fs::remove_file(&path).unwrap(),
        }
        let before = snapshot(copy.path());
        let o = run(&["train", "--resume", copy.path().to_str().unwrap(), "--episodes", "8"]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{case}: {err}");
        let said = match cut {
            Some(len) => {
                format!("replay.bin is not a usable replay file: it holds {len} bytes, too few for its 24-byte header")
            }
            None => "replay.bin is missing where its checkpoint needs transitions 0..".to_string(),
        };
        assert!(err.contains(&said) && !err.contains("os error") && !err.contains("fill whole"), "{case}: {err}");
        assert!(before == snapshot(copy.path()), "{case}: a refused resume changed the run");
    }
}

#[test]
fn links_devices_and_pipes_are_refused_where_a_run_reads_and_writes() {
    let dir = tempfile::tempdir().unwrap();
    let copy = dir.path().join("run");
    std::fs::create_dir(&copy).unwrap();
    copy_trained_run_into(&copy);
    let r = copy.to_str().unwrap();
    // metrics.csv a link to a file elsewhere: the resume does not append to that file.
    let elsewhere = dir.path().join("elsewhere.csv");
    std::fs::rename(copy.join("metrics.csv"), &elsewhere).unwrap();
    std::os::unix::fs::symlink(&elsewhere, copy.join("metrics.csv")).unwrap();
    let kept = read(&elsewhere);
    let o = run(&["train", "--resume", r, "--episodes", "8"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("symbolic link"), "{err}");
    assert_eq!(read(&elsewhere), kept, "a resume wrote through the link");
    std::fs::remove_file(copy.join("metrics.csv")).unwrap();
    std::fs::rename(&elsewhere, copy.join("metrics.csv")).unwrap();

    // The weights a link to /dev/zero: refused at once, not read until memory runs out.
    let weights = copy.join("checkpoint.safetensors");
    std::fs::rename(&weights, dir.path().join("weights")).unwrap();
    std::os::unix::fs::symlink("/dev/zero", &weights).unwrap();
    for args in [&["rollout", "--checkpoint", r, "--skill", "0"][..], &["train", "--resume", r, "--episodes", "8"]] {
        let o = run(args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {err}");
        assert!(err.contains("not a regular file"), "{args:?}: {err}");
    }
    std::fs::remove_file(&weights).unwrap();
    // Bytes past what the header gives are refused too.
    let mut grown = std::fs::read(dir.path().join("weights")).unwrap();
    grown.extend_from_slice(&[0; 64]);
    std::fs::write(&weights, &grown).unwrap();
    let err = checkpoint::load(&CpuBackend::<f32>::new(), &copy).err().expect("refused").to_string();
    assert!(err.contains("where its header says"), "{err}");

    // An actions file or a config that is a device or a pipe is refused without waiting.
    let pipe = dir.path().join("pipe");
    let c = std::ffi::CString::new(pipe.to_str().unwrap()).unwrap();
    assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
    let out = dir.path().join("out");
    for args in [
        vec!["rollout", "--env", "mountain-car", "--actions", "/dev/zero", "--out", out.to_str().unwrap()],
        vec!["rollout", "--env", "mountain-car", "--actions", pipe.to_str().unwrap()],
        vec!["train", "--config", pipe.to_str().unwrap(), "--out", out.to_str().unwrap()],
    ] {
        let o = run(&args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {err}");
        assert!(err.contains("not a regular file"), "{args:?}: {err}");
    }
    assert!(!out.exists());

    // A table written into place over a pipe, or over a link (here to a device), is refused,
    // each left as it was: the rename would have replaced it (run as root, a --csv of /dev/null
    // had made /dev/null a file).
    let device_link = dir.path().join("null.csv");
    std::os::unix::fs::symlink("/dev/null", &device_link).unwrap();
    for (csv, why) in [(&pipe, "it is not a regular file"), (&device_link, "it is a symbolic link")] {
        let o = run(&["table", r, "--csv", csv.to_str().unwrap()]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{err}");
        assert!(err.contains(&format!("cannot write {}: {why}", csv.display())), "{err}");
    }
    assert!(std::fs::symlink_metadata(&pipe).unwrap().file_type().is_fifo());
    assert!(std::fs::symlink_metadata(&device_link).unwrap().file_type().is_symlink());
}

/// `table --csv` aimed at a run's own file is refused before anything is read or written (it
/// had replaced the run's rounds with the table), and a run named twice is refused by `table`,
/// `plot` and `report` (it would count twice in every mean).
#[test]
fn the_result_commands_neither_write_over_a_run_nor_count_it_twice() {
    let source = trained_run();
    let dir = tempfile::tempdir().unwrap();
    let copy = dir.path().join("run");
    std::fs::create_dir(&copy).unwrap();
    for entry in std::fs::read_dir(source).unwrap().flatten() {
        std::fs::copy(entry.path(), copy.join(entry.file_name())).unwrap();
    }
    let before = snapshot(&copy);
    let r = copy.to_str().unwrap();
    for name in ["metrics.csv", "config.toml", "schedule.csv"] {
        let target = copy.join(name);
        let o = run(&["table", r, "--csv", target.to_str().unwrap()]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{name}: {err}");
        assert!(err.contains("is a file the run in") && err.contains("keeps"), "{name}: {err}");
    }
    let o = run(&["table", r, "--csv", r]);
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("is a folder"));
    assert_eq!(snapshot(&copy), before, "a refused table changed the run");
    // A file of the table's own beside the run's is written, and written again.
    let mine = copy.join("table.csv");
    for _ in 0..2 {
        ok(&run(&["table", r, "--csv", mine.to_str().unwrap()]));
    }
    assert!(read(&mine).starts_with("env,method,runs"));
    // A file that cannot be made is named as given, not as the temporary file it is written
    // through, and the refusal comes before any table is printed.
    let o = run(&["table", r, "--csv", "/proc/table.csv"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("cannot write /proc/table.csv:") && !err.contains(".tmp"), "{err}");
    assert!(o.stdout.is_empty(), "a refused table printed: {}", String::from_utf8_lossy(&o.stdout));

    let again = format!("{}/../run", r);
    let figures = dir.path().join("figures");
    let page = dir.path().join("page");
    for args in [
        vec!["table", r, again.as_str()],
        vec!["plot", r, again.as_str(), "--out", figures.to_str().unwrap()],
        vec!["report", r, r, "--no-videos", "--out", page.to_str().unwrap()],
    ] {
        let o = run(&args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {err}");
        assert!(err.contains("is given twice") && !err.contains("panicked"), "{args:?}: {err}");
    }
    assert!(!figures.exists() && !page.exists(), "a refused command made its folder");
}
