//! Runs that survive: a run stopped at any moment (SIGKILL, SIGINT, SIGTERM) and resumed with
//! `train --resume` writes what the run never stopped writes, byte for byte; a diverging run stops
//! with the quantity named and keeps its last good checkpoint.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use iterdiayn_gpu::backend::CpuBackend;
use iterdiayn_gpu::run::checkpoint;

use crate::common::{assert_same_files, events, ok, read, run, signal, spawn, wait_for, with_overrides};

/// A run long enough to be stopped on the way: 3 copies of `env`, 200-step episodes, a
/// checkpoint every 3 rounds, `episodes` rounds.
fn args(env: &str, out: &Path, episodes: &str, extra: &[&str]) -> Vec<String> {
    let out = out.to_str().expect("a UTF-8 path");
    let defaults = vec![
        "train",
        "--env",
        env,
        "--envs",
        "3",
        "--episodes",
        episodes,
        "--max-episode-steps",
        "200",
        "--hidden",
        "32",
        "--batch",
        "32",
        "--method",
        "naive",
        "--interval",
        "4",
        "--min-rounds",
        "2",
        "--max-skills",
        "6",
        "--checkpoint-every",
        "3",
        "--device",
        "cpu",
        // One thread steps the copies: tiny runs gain nothing from a pool, and the tests run
        // two at a time on two cores.
        "--env-threads",
        "1",
        "--out",
        out,
    ];
    with_overrides(defaults, extra).into_iter().map(String::from).collect()
}

/// The files a resumed run must write as the run never stopped writes them.
const SAME: &[&str] = &["metrics.csv", "schedule.csv", "checkpoint.safetensors", "checkpoint.json", "config.toml"];

/// Compare the files of two runs byte for byte.
fn assert_same(reference: &Path, resumed: &Path, what: &str) {
    assert_same_files(reference, resumed, SAME, &format!("{what}, against the run never stopped"));
}

/// The run `env` trains for `episodes` rounds without a stop, moved to `<out>.reference`; the
/// path `out` is then free for the run that will be stopped (so both name the same folder).
fn reference(env: &str, out: &Path, episodes: &str, extra: &[&str]) -> PathBuf {
    ok(&run(&args(env, out, episodes, extra)));
    let moved = out.with_extension("reference");
    std::fs::rename(out, &moved).unwrap();
    moved
}

/// Kill the run with SIGKILL `later` checkpoint intervals after its second checkpoint (0.0: at
/// once), resume it with `--episodes episodes`, and compare with the reference. The interval is the
/// run's own, timed between its first two checkpoints, so the kill lands as many rounds on however
/// fast the machine is. The run is set to the reference's `episodes`, so that a kill that comes
/// late (the test's thread held up on a loaded machine) finds the reference's run finished, not
/// one trained past it. Returns the delay it waited and whether the kill found the run still going.
fn killed_and_resumed(
    env: &str,
    out: &Path,
    reference: &Path,
    episodes: &str,
    extra: &[&str],
    later: f64,
) -> (Duration, bool) {
    let mut child = spawn(&args(env, out, episodes, extra));
    wait_for(&mut child, out, "checkpoint", 1);
    let first = Instant::now();
    wait_for(&mut child, out, "checkpoint", 2);
    let delay = first.elapsed().mul_f64(later);
    std::thread::sleep(delay);
    _ = child.kill();
    let killed = !child.wait().unwrap().success();
    if killed {
        let resumed = run(&["train", "--resume", out.to_str().unwrap(), "--episodes", episodes]);
        ok(&resumed);
        assert!(events(out, "resume") >= 1);
    }
    assert_same(reference, out, &format!("{env} killed {delay:?} after its second checkpoint"));
    (delay, killed)
}

fn resume_equals_the_run_never_stopped(env: &str) {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let reference = reference(env, &out, "18", &[]);
    let (_, killed) = killed_and_resumed(env, &out, &reference, "18", &[], 0.0);
    assert!(killed, "the run was killed before it finished");
}

#[test]
fn mountain_car_resumed_after_a_kill_is_the_run_never_stopped() {
    resume_equals_the_run_never_stopped("mountain-car");
}

#[test]
fn bipedal_walker_resumed_after_a_kill_is_the_run_never_stopped() {
    resume_equals_the_run_never_stopped("bipedal-walker");
}

#[cfg(feature = "mujoco")]
#[test]
fn hopper_resumed_after_a_kill_is_the_run_never_stopped() {
    resume_equals_the_run_never_stopped("hopper");
}

#[cfg(feature = "gpu")]
#[test]
fn a_gpu_run_resumed_after_a_kill_is_the_run_never_stopped() {
    // On the software adapter in CI: fewer rounds, the same check.
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let gpu = ["--device", "gpu", "--hidden", "16", "--batch", "16", "--max-episode-steps", "60"];
    let reference = reference("mountain-car", &out, "12", &gpu);
    let (_, killed) = killed_and_resumed("mountain-car", &out, &reference, "12", &gpu, 0.0);
    assert!(killed, "the run was killed before it finished");
}

#[test]
fn runs_killed_at_random_moments_resume_to_the_run_never_stopped() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    // Shorter episodes and a checkpoint every 2 rounds: kills land in steps, updates and writes.
    let extra = ["--max-episode-steps", "80", "--checkpoint-every", "2"];
    let reference = reference("mountain-car", &out, "30", &extra);
    // Moments from a fixed stream, so a failure repeats: up to three checkpoint intervals (six
    // rounds) after the second checkpoint, well short of the reference's 30 rounds on any machine.
    let mut state = 0x2545_f491_4f6c_dd1du64;
    let mut kills = 0;
    for trial in 0..5 {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        let later = (state % 1000) as f64 / 1000.0 * 3.0;
        std::fs::remove_dir_all(&out).ok();
        let (delay, killed) = killed_and_resumed("mountain-car", &out, &reference, "30", &extra, later);
        let what = if killed { "killed, resumed the same" } else { "finished before the kill, the same" };
        eprintln!("trial {trial}: {delay:?} ({later:.2} checkpoint intervals) after the second checkpoint: {what}");
        kills += usize::from(killed);
    }
    assert!(kills >= 1, "no trial's kill found the run still going");
}

/// Stop the run with `sig` after its first checkpoint: it writes a checkpoint, flushes its files,
/// says how to go on and exits with `code`; resumed, it is the run never stopped.
fn stopped_by(sig: i32, code: i32, name: &str) {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let reference = reference("mountain-car", &out, "18", &[]);
    let mut child = spawn(&args("mountain-car", &out, "1000000", &[]));
    wait_for(&mut child, &out, "checkpoint", 1);
    signal(&child, sig);
    stopped_as_asked(child, &out, code, name);
    ok(&run(&["train", "--resume", out.to_str().unwrap(), "--episodes", "18"]));
    assert_same(&reference, &out, name);
}

/// The stopped run `child` in `out` exited with `code`, named the signal `name` and the resume
/// command, logged one `stopped` event, and left a checkpoint that counts the rounds metrics.csv
/// holds, every line whole; returns those rounds.
fn stopped_as_asked(child: std::process::Child, out: &Path, code: i32, name: &str) -> usize {
    let output = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(code), "{stderr}");
    assert!(stderr.contains(name) && stderr.contains(&format!("train --resume {}", out.display())), "{stderr}");
    assert_eq!(events(out, "stopped"), 1, "the run stopped as asked, not at once: {stderr}");
    let (_, state) = checkpoint::load(&CpuBackend::<f32>::new(), out).unwrap();
    let metrics = read(out.join("metrics.csv"));
    assert!(metrics.ends_with('\n'));
    assert_eq!(metrics.lines().count() - 1, state.rounds, "one row per round the checkpoint counts");
    state.rounds
}

/// A run another process is training is refused to a second one, in one sentence: a second
/// `train --resume` (the two had written their rounds into one metrics.csv, each round twice), a
/// grid over its folder, a fresh run into it. The first trains on, and stops with its run whole.
#[test]
fn a_run_being_trained_is_refused_to_a_second_process() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    ok(&run(&args("mountain-car", &out, "4", &[])));
    let o = out.to_str().unwrap().to_string();
    let mut child = spawn(&["train", "--resume", &o, "--episodes", "1000000"].map(String::from));
    wait_for(&mut child, &out, "resume", 1);
    // Five rounds, one past the run's four: were it not refused, it would end soon, not hang.
    let second = run(&["train", "--resume", &o, "--episodes", "5"]);
    let err = String::from_utf8_lossy(&second.stderr);
    assert_eq!(second.status.code(), Some(1), "{err}");
    assert!(err.contains(&format!("{o} is being trained by another process now")), "{err}");
    assert_eq!(err.lines().filter(|l| l.starts_with("error:")).count(), 1, "{err}");
    let fresh = run(&args("mountain-car", &out, "4", &[]));
    assert!(!fresh.status.success() && String::from_utf8_lossy(&fresh.stderr).contains("already holds a run"));
    assert!(child.try_wait().unwrap().is_none(), "the first process trains on");
    signal(&child, libc::SIGINT);
    stopped_as_asked(child, &out, 130, "SIGINT");
    let metrics = read(out.join("metrics.csv"));
    let rounds: Vec<&str> = metrics.lines().skip(1).map(|l| l.split(',').next().unwrap()).collect();
    let mut once = rounds.clone();
    once.dedup();
    assert_eq!(rounds, once, "each round once in metrics.csv");
    assert_eq!(events(&out, "resume"), 1, "one process resumed the run");
}

#[test]
fn sigint_checkpoints_and_exits_130() {
    stopped_by(libc::SIGINT, 130, "SIGINT");
}

/// `timeout -s INT` sends its one SIGINT twice, to the process and then to its group: the run
/// takes it for one Ctrl-C, not two, and stops with its checkpoint.
#[test]
fn one_sigint_delivered_twice_stops_once_with_its_checkpoint() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    // Wider networks, so that the run is still stopping when the second copy arrives.
    let wide = ["--hidden", "256", "--batch", "256"];
    let mut child = spawn(&args("mountain-car", &out, "1000000", &wide));
    wait_for(&mut child, &out, "checkpoint", 1);
    signal(&child, libc::SIGINT);
    std::thread::sleep(Duration::from_millis(1));
    signal(&child, libc::SIGINT);
    let rounds = stopped_as_asked(child, &out, 130, "SIGINT");
    ok(&run(&["train", "--resume", out.to_str().unwrap(), "--episodes", &(rounds + 1).to_string()]));
}

#[test]
fn sigterm_checkpoints_and_exits_143() {
    stopped_by(libc::SIGTERM, 143, "SIGTERM");
}

#[test]
fn a_finished_run_trains_further_as_if_it_had_been_set_longer() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let reference = reference("mountain-car", &out, "14", &[]);
    // 3 copies end together: the run set to 10 rounds sees rounds past 10 in its last iteration.
    ok(&run(&args("mountain-car", &out, "10", &[])));
    let again = run(&["train", "--resume", out.to_str().unwrap()]);
    assert!(!again.status.success());
    let err = String::from_utf8_lossy(&again.stderr);
    assert!(err.contains("--episodes above"), "{err}");
    ok(&run(&["train", "--resume", out.to_str().unwrap(), "--episodes", "14"]));
    assert_same(&reference, &out, "trained further");
}

#[test]
fn resume_refuses_what_it_cannot_continue() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    ok(&run(&args("mountain-car", &out, "6", &[])));
    let refused = |extra: &[&str], needle: &str| {
        let mut a = vec!["train", "--resume", out.to_str().unwrap(), "--episodes", "9"];
        a.extend_from_slice(extra);
        let o = run(&a);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{extra:?}: {err}");
        assert!(err.contains(needle) && err.lines().count() == 1, "{extra:?}: {err}");
        assert!(!err.contains("panicked"), "{err}");
    };
    refused(&["--hidden", "64"], "--hidden (32 → 64)");
    refused(&["--lr", "0.001"], "--lr");
    // A run made on another engine (as a walker trained on Box2D is resumed by a build of
    // rapier): the refusal names both engines, and the run's record is left as it was.
    let record = out.join("provenance.toml");
    let made = read(&record);
    let other = made.replace("engine = \"plain Rust\"", "engine = \"Box2D 2.3 (pybox2d 2.3.2's C++ source)\"");
    assert_ne!(made, other, "{made}");
    std::fs::write(&record, &other).unwrap();
    refused(
        &[],
        "trained with its environment on Box2D 2.3 (pybox2d 2.3.2's C++ source), and this build runs it on plain Rust",
    );
    assert_eq!(read(&record), other);
    std::fs::write(&record, &made).unwrap();
    let not_a_run = dir.path().join("empty");
    std::fs::create_dir(&not_a_run).unwrap();
    let o = run(&["train", "--resume", not_a_run.to_str().unwrap()]);
    assert!(String::from_utf8_lossy(&o.stderr).contains("not a run folder"), "{o:?}");
    // A run folder without a checkpoint yet.
    let early = dir.path().join("early");
    std::fs::create_dir(&early).unwrap();
    std::fs::copy(out.join("config.toml"), early.join("config.toml")).unwrap();
    let o = run(&["train", "--resume", early.to_str().unwrap()]);
    assert!(String::from_utf8_lossy(&o.stderr).contains("no checkpoint yet"), "{o:?}");
    // A counted file gone is said as gone, and refused before any other is cut back to its
    // count: metrics.csv keeps a row written after the checkpoint, and nothing is made in the
    // missing file's place.
    let (metrics, schedule) = (out.join("metrics.csv"), out.join("schedule.csv"));
    let (rows, plan) = (read(&metrics), read(&schedule));
    std::fs::write(&metrics, format!("{rows}a row after the checkpoint\n")).unwrap();
    std::fs::remove_file(&schedule).unwrap();
    let o = run(&["train", "--resume", out.to_str().unwrap(), "--episodes", "9"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    let said = format!("schedule.csv is missing where its checkpoint counted {} bytes", plan.len());
    assert!(err.contains(&said), "{err}");
    assert!(!schedule.exists(), "a refused resume made schedule.csv");
    assert!(read(&metrics).ends_with("a row after the checkpoint\n"), "a refused resume cut metrics.csv");
    std::fs::write(&metrics, &rows).unwrap();
    std::fs::write(&schedule, &plan).unwrap();
    // Nothing of the refused resumes touched the run.
    let (_, state) = checkpoint::load(&CpuBackend::<f32>::new(), &out).unwrap();
    assert_eq!(state.rounds, 6);
    assert_eq!(read(out.join("metrics.csv")).lines().count(), 7);
}

#[test]
fn a_diverging_run_stops_names_the_quantity_and_keeps_a_finite_checkpoint() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    // Few updates per step, so that rounds (and their checkpoints) pass before the weights blow up.
    let extra = ["--lr", "1e3", "--auto-alpha", "--checkpoint-every", "1", "--max-episode-steps", "20"];
    let o = run(&args("mountain-car", &out, "300", &[&extra[..], &["--updates-per-step", "0.05"]].concat()));
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("training diverged") && err.contains(", update ") && err.contains("--lr"), "{err}");
    assert!(err.contains("is NaN") || err.contains("is inf") || err.contains("holds"), "{err}");
    assert!(err.contains("the last good checkpoint in"), "{err}");
    assert_eq!(events(&out, "diverged"), 1);
    // The last checkpoint loads (loading refuses values that are not finite) and was trained.
    let (agent, state) = checkpoint::load(&CpuBackend::<f32>::new(), &out).expect("the last good checkpoint loads");
    assert!(agent.updates > 0 && state.rounds > 0);
}

#[test]
fn learning_rates_that_overflow_f32_are_refused_at_parse_time() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let o = run(&args("mountain-car", &out, "6", &["--lr", "1e308"]));
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("--lr") && err.contains("32-bit"), "{err}");
    assert!(!out.exists(), "a refused run leaves no folder");
}
