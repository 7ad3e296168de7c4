//! Grids: each run of a grid, side by side with runs of other methods, seeds and settings, is
//! the run its settings give alone, byte for byte, on the CPU and on the GPU; a grid that
//! stopped part way trains only what is left; array tasks slice it; bad grids are refused.

use std::path::{Path, PathBuf};

use iterdiayn_gpu::grid::Grid;

use crate::common::{assert_same_files, ok, read, run, signal, spawn, tiny_args, wait_for, with_overrides};

/// Every file two runs computed alike hold (the log holds times).
const SAME: &[&str] =
    &["metrics.csv", "schedule.csv", "checkpoint.safetensors", "checkpoint.json", "config.toml", "replay.bin"];

/// `grid` of 2 methods × 2 values of R × 2 seeds of the tiny mountain-car run into `out`;
/// `extra` overrides or adds flags.
pub fn grid_args(out: &Path, extra: &[&str]) -> Vec<String> {
    let mut args = tiny_args(out, &[]);
    args[0] = "grid".into();
    let grid = ["--methods", "naive,diverse1", "--seeds", "0,1", "--sweep", "min-rounds=1,2"];
    let schedules = ["--interval", "2", "--window", "2"];
    let all: Vec<&str> = args.iter().map(String::as_str).chain(grid).chain(schedules).collect();
    with_overrides(all, extra).into_iter().map(String::from).collect()
}

/// The run folders `grid.toml` names in `folder`.
pub fn run_dirs(folder: &Path) -> Vec<PathBuf> {
    Grid::load(folder).unwrap().runs.iter().map(|r| folder.join(&r.dir)).collect()
}

/// Train each run of the grid in `folder` alone from its own config.toml into `alone/`, and
/// compare.
fn each_run_is_the_run_alone(folder: &Path, alone: &Path, what: &str) {
    for dir in run_dirs(folder) {
        let out = alone.join(dir.file_name().unwrap());
        let config = dir.join("config.toml");
        ok(&run(&["train", "--config", config.to_str().unwrap(), "--out", out.to_str().unwrap()]));
        assert_same_files(&dir, &out, SAME, &format!("{what}: {} against the run alone", dir.display()));
    }
}

fn grid_on(device: &str) {
    let tmp = tempfile::tempdir().unwrap();
    let folder = tmp.path().join("grid");
    // Every run in one pass: two methods, two values of R and two seeds on one run axis.
    ok(&run(&grid_args(&folder, &["--device", device, "--runs-per-pass", "8"])));
    let dirs = run_dirs(&folder);
    assert_eq!(dirs.len(), 8);
    for dir in &dirs {
        let name = dir.file_name().unwrap().to_string_lossy().to_string();
        let config = read(dir.join("config.toml"));
        let r = if name.contains("min-rounds-1") { "1" } else { "2" };
        assert!(config.contains(&format!("min_rounds = {r}\n")), "{name}: {config}");
        assert!(config.contains(&format!("seed = {}", &name[name.len() - 1..])), "{name}: {config}");
        // The naive schedule fires every 2 rounds, so its runs' skill counts move.
        if name.starts_with("naive") {
            assert!(read(dir.join("schedule.csv")).lines().count() > 1, "{name} never added a skill");
        }
    }
    each_run_is_the_run_alone(&folder, &tmp.path().join("alone"), &format!("{device} grid"));
    // The table reads the grid folder and keeps the values of R apart.
    let table = run(&["table", folder.to_str().unwrap()]);
    ok(&table);
    let text = String::from_utf8_lossy(&table.stdout);
    for row in ["naive [min_rounds=1]", "naive [min_rounds=2]", "diverse1 [min_rounds=1]", "diverse1 [min_rounds=2]"] {
        assert!(text.contains(row), "no row {row}: {text}");
    }
}

#[test]
fn each_run_of_a_grid_on_the_cpu_is_the_run_its_settings_give_alone() {
    grid_on("cpu");
}

#[cfg(feature = "gpu")]
#[test]
fn each_run_of_a_grid_on_the_gpu_is_the_run_its_settings_give_alone() {
    crate::gpu::gpu();
    grid_on("gpu");
}

#[test]
fn a_grid_started_again_trains_only_the_runs_not_yet_trained() {
    let tmp = tempfile::tempdir().unwrap();
    let folder = tmp.path().join("grid");
    let f = folder.to_str().unwrap();
    // The plan alone (a Slurm array of 4 tasks of 2 runs), then task 1's runs.
    ok(&run(&grid_args(&folder, &["--runs-per-task", "2", "--slurm"])));
    assert!(read(folder.join("grid.sbatch")).contains("#SBATCH --array=0-3"));
    ok(&run(&["grid", "--task", "1", f]));
    let dirs = run_dirs(&folder);
    let trained: Vec<bool> = dirs.iter().map(|d| d.join("checkpoint.safetensors").exists()).collect();
    assert_eq!(trained, [false, false, true, true, false, false, false, false]);
    let logs: Vec<String> = dirs[2..4].iter().map(|d| read(d.join("log.jsonl"))).collect();
    // The whole grid: task 1's runs are left as they are.
    let again = run(&["grid", f]);
    ok(&again);
    let said = String::from_utf8_lossy(&again.stderr);
    assert!(said.contains("2 finished, 0 to resume, 6 to train"), "{said}");
    assert_eq!(dirs[2..4].iter().map(|d| read(d.join("log.jsonl"))).collect::<Vec<_>>(), logs);
    let finished = run(&["grid", f]);
    ok(&finished);
    assert!(String::from_utf8_lossy(&finished.stderr).contains("8 finished, 0 to resume, 0 to train"));
    each_run_is_the_run_alone(&folder, &tmp.path().join("alone"), "a grid trained in three goes");
}

#[test]
fn a_grid_stopped_by_sigint_goes_on_where_it_stopped() {
    let tmp = tempfile::tempdir().unwrap();
    let folder = tmp.path().join("grid");
    // Longer runs (30 rounds, so the signal after the second checkpoint lands part way), two side
    // by side, a checkpoint every round; one seed, so four runs: two to stop part way and two not
    // yet started.
    let long = [
        "--episodes",
        "90",
        "--max-episode-steps",
        "60",
        "--checkpoint-every",
        "1",
        "--runs-per-pass",
        "2",
        "--seeds",
        "0",
    ];
    let mut child = spawn(&grid_args(&folder, &long));
    let first = folder.join("naive__min-rounds-1__seed-0");
    wait_for(&mut child, &first, "checkpoint", 2);
    signal(&child, libc::SIGINT);
    let output = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(130), "{stderr}");
    assert!(
        stderr.contains(&format!("the grid goes on where it stopped with: iterdiayn-gpu grid {}", folder.display())),
        "{stderr}"
    );
    let again = run(&["grid", folder.to_str().unwrap()]);
    ok(&again);
    assert!(
        String::from_utf8_lossy(&again.stderr).contains("0 finished, 2 to resume, 2 to train"),
        "{}",
        String::from_utf8_lossy(&again.stderr)
    );
    each_run_is_the_run_alone(&folder, &tmp.path().join("alone"), "a grid stopped and started again");
}

/// A grid's stopped run whose settings in grid.toml were edited since its checkpoint is refused
/// naming grid.toml and each setting with both values (an edited --env had been blamed on the
/// build), and the run is left as it was.
#[test]
fn a_grid_toml_edited_after_a_runs_checkpoint_is_named() {
    let tmp = tempfile::tempdir().unwrap();
    let folder = tmp.path().join("grid");
    let f = folder.to_str().unwrap();
    ok(&run(&grid_args(&folder, &["--methods", "baseline", "--seeds", "0", "--sweep", "skills=3"])));
    let plan = folder.join("grid.toml");
    let written = read(&plan);
    let dir = &run_dirs(&folder)[0];
    let metrics = read(dir.join("metrics.csv"));
    // More rounds make the finished run one to resume; the environment is another.
    let edited = written.replace("episodes = 6", "episodes = 9").replace("env = \"mountain-car\"", "env = \"swimmer\"");
    assert_ne!(edited, written);
    std::fs::write(&plan, &edited).unwrap();
    let o = run(&["grid", f]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    let said =
        format!("{} no longer holds the settings the checkpoint in {} was trained with", plan.display(), dir.display());
    assert!(
        err.contains(&said) && err.contains("--env (\"mountain-car\" in the checkpoint, \"swimmer\" in the file)"),
        "{err}"
    );
    assert!(!err.contains("engine") && !err.contains("MuJoCo"), "{err}");
    assert_eq!(read(dir.join("metrics.csv")), metrics);
}

#[test]
fn bad_grids_get_one_sentence_and_a_failing_exit() {
    let tmp = tempfile::tempdir().unwrap();
    let folder = tmp.path().join("grid");
    let f = folder.to_str().unwrap();
    let refused = |args: Vec<String>, needle: &str| {
        let o = run(&args);
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{args:?} was accepted");
        assert!(stderr.contains(needle), "{args:?}: {stderr}");
        assert!(!stderr.contains("panicked"), "{args:?}: {stderr}");
    };
    let words = |w: &[&str]| w.iter().map(|s| s.to_string()).collect::<Vec<_>>();
    refused(
        grid_args(&folder, &["--methods", "naive,bogus"]),
        "--methods takes one of baseline, naive, envinformed, diverse1, diverse2, not 'bogus'",
    );
    refused(grid_args(&folder, &["--sweep", "threshold="]), "a value is empty");
    // A sweep only of what a method ignores trains it once, and says so.
    let once = tmp.path().join("once");
    let o = run(&with_overrides(
        grid_args(&once, &["--methods", "naive", "--seeds", "0"]).iter().map(String::as_str).collect(),
        &["--sweep", "threshold=0.5,0.7", "--slurm"],
    ));
    ok(&o);
    assert!(String::from_utf8_lossy(&o.stderr).contains("naive ignores --threshold"), "{o:?}");
    assert_eq!(run_dirs(&once).len(), 1);
    refused(grid_args(&folder, &["--sweep", "hidden=16,32"]), "--hidden shapes the networks");
    refused(grid_args(&folder, &["--method", "naive"]), "grid takes --methods, not --method");
    refused(grid_args(&folder, &["--seed", "3"]), "grid takes --seeds");
    refused(words(&["grid", "--env", "mountain-car"]), "grid needs --out FOLDER");
    refused(grid_args(&folder, &["--env", "no-such-env"]), "no-such-env");
    assert!(!folder.exists(), "a refused grid made its folder");
    refused(words(&["grid", tmp.path().to_str().unwrap()]), "is not a grid folder");
    ok(&run(&grid_args(&folder, &["--slurm", "--runs-per-task", "3"])));
    refused(words(&["grid", "--task", "3", f]), "--task 3 is out of range: this grid has 3 tasks");
    refused(words(&["grid", "--episodes", "9", f]), "--episodes cannot be given with a grid folder");
    refused(grid_args(&folder, &["--seeds", "0,1,2"]), "holds another grid");
    refused(grid_args(&folder, &["--slurm", "--time", "1:00\nrm"]), "not a Slurm time limit");
    refused(grid_args(&folder, &["--slurm", "--partition", "gpu\nrm"]), "not a Slurm value");
}

/// A plan of two runs with settings of their own (a method, a schedule, a replay size, a skill
/// cap each), on the tiny mountain-car run's shared settings.
const PLAN: &str = r#"
description = "two runs with settings of their own"
[settings]
env = "mountain-car"
envs = 3
episodes = 6
max_episode_steps = 25
hidden = 16
batch = 16
env_threads = 1
rules = "reference"

[[runs]]
method = "naive"
interval = 2
min_rounds = 1
max_skills = 5
seeds = [0, 1]

[[runs]]
name = "d1-small-replay"
method = "diverse1"
window = 2
buffer_size = 60
max_skills = 4
seeds = [1]
"#;

#[test]
fn a_plans_runs_are_the_runs_their_flags_give_and_the_grid_goes_on_from_small_files() {
    let tmp = tempfile::tempdir().unwrap();
    let plan = tmp.path().join("plan.toml");
    std::fs::write(&plan, PLAN).unwrap();
    let folder = tmp.path().join("grid");
    let (p, f) = (plan.to_str().unwrap(), folder.to_str().unwrap());
    ok(&run(&["grid", "--plan", p, "--out", f, "--device", "cpu"]));
    let names: Vec<String> =
        run_dirs(&folder).iter().map(|d| d.file_name().unwrap().to_string_lossy().into()).collect();
    assert_eq!(names, ["naive__seed-0", "naive__seed-1", "d1-small-replay__seed-1"]);
    // The same runs given as flags, byte for byte.
    let flags: [(&str, Vec<&str>); 3] = [
        ("naive__seed-0", vec!["--method", "naive", "--interval", "2", "--min-rounds", "1", "--seed", "0"]),
        ("naive__seed-1", vec!["--method", "naive", "--interval", "2", "--min-rounds", "1", "--seed", "1"]),
        (
            "d1-small-replay__seed-1",
            vec!["--method", "diverse1", "--window", "2", "--buffer-size", "60", "--max-skills", "4", "--seed", "1"],
        ),
    ];
    for (name, own) in flags {
        let out = tmp.path().join("alone").join(name);
        let extra: Vec<&str> = ["--rules", "reference", "--device", "cpu"].into_iter().chain(own).collect();
        let mut args = tiny_args(&out, &extra);
        // The plan leaves --skills at its default.
        let at = args.iter().position(|a| a == "--skills").unwrap();
        args.drain(at..at + 2);
        ok(&run(&args));
        assert_same_files(&folder.join(name), &out, SAME, &format!("the plan's {name} against its flags"));
    }
    let d1 = read(folder.join("d1-small-replay__seed-1/config.toml"));
    assert!(d1.contains("buffer_size = 60") && d1.contains("max_skills = 4") && d1.contains("window = 2"), "{d1}");
    // A clone that holds only the small files: the finished runs are recognised from them, and a
    // run with no checkpoint and no end starts again.
    for name in &names {
        for file in ["checkpoint.safetensors", "checkpoint.json", "replay.bin"] {
            std::fs::remove_file(folder.join(name).join(file)).unwrap();
        }
    }
    let events = std::fs::read_dir(folder.join("naive__seed-1"))
        .unwrap()
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().starts_with("events.out"));
    for e in events {
        std::fs::remove_file(e.path()).unwrap();
    }
    let log = folder.join("naive__seed-1/log.jsonl");
    let kept: Vec<String> = read(&log).lines().filter(|l| !l.contains("\"end\"")).map(String::from).collect();
    std::fs::write(&log, kept.join("\n") + "\n").unwrap();
    let again = run(&["grid", f]);
    ok(&again);
    let said = String::from_utf8_lossy(&again.stderr);
    assert!(said.contains("2 finished, 0 to resume, 1 to train"), "{said}");
    assert_same_files(
        &folder.join("naive__seed-1"),
        &tmp.path().join("alone/naive__seed-1"),
        &["metrics.csv", "schedule.csv"],
        "the run trained again",
    );
}

#[test]
fn bad_plans_get_one_sentence_naming_what_is_wrong() {
    let tmp = tempfile::tempdir().unwrap();
    let plan = tmp.path().join("plan.toml");
    let out = tmp.path().join("grid");
    let (p, o) = (plan.to_str().unwrap(), out.to_str().unwrap());
    let refused = |text: &str, extra: &[&str], needle: &str| {
        std::fs::write(&plan, text).unwrap();
        let mut args = vec!["grid", "--plan", p, "--out", o];
        args.extend_from_slice(extra);
        let o = run(&args);
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{text} was accepted");
        assert!(stderr.contains(needle) && !stderr.contains("panicked"), "{text}: {stderr}");
    };
    let run_of =
        |extra: &str| format!("[settings]\nenv = \"mountain-car\"\n[[runs]]\nmethod = \"naive\"\nseeds = [0]\n{extra}");
    refused("[settings", &[], "not valid TOML");
    refused("[settings]\nenv = \"mountain-car\"\n", &[], "lists no runs");
    refused(&run_of("hiden = 3"), &[], "\"hiden\", which is not a setting");
    refused(&run_of("seed = 3"), &[], "sets seed, which a plan gives otherwise");
    refused(&run_of("hidden = 32"), &["--hidden", "64"], "--hidden on the command line gives too");
    refused(&run_of("interval = 0"), &[], "--interval must be at least 1");
    refused(&run_of("interval = \"x\""), &[], "run 1");
    refused("[[runs]]\nmethod = \"naive\"\n", &[], "has no seeds");
    refused(&run_of("[[runs]]\nmethod = \"naive\"\nseeds = [0]"), &[], "share the folder naive__seed-0");
    refused(&run_of("name = \"../x\""), &[], "name must be text of letters");
    refused(
        "[runs]\nmethod = \"naive\"\nseeds = [0]\n",
        &[],
        "[runs] is a single table: write [[runs]], with two brackets",
    );
    refused("runs = 3\n", &[], "runs holds a value of type integer where [[runs]] tables belong");
    refused("runs = []\n", &[], "lists no runs");
    refused(&run_of(""), &["--methods", "naive"], "cannot be used with");
    assert!(!out.exists(), "a refused plan made its grid folder");
}

/// No folder name reaches a job script's commands: a hostile grid folder is quoted where the
/// script runs it, kept out of its comments, and refused where Slurm would read it unquoted or a
/// newline would end a line; the script parses, and run with the program stood in for by `echo`
/// it runs that and nothing else.
#[test]
fn no_grid_folder_name_runs_as_a_command_of_the_job_script() {
    let tmp = tempfile::tempdir().unwrap();
    let inject = tmp.path().join("g\necho INJECTED > x #");
    let o = run(&grid_args(&inject, &["--slurm"]));
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("control character"), "{o:?}");
    assert!(!tmp.path().join("x").exists());
    let spaced = tmp.path().join("a b");
    let o = run(&grid_args(&spaced, &["--slurm"]));
    assert!(String::from_utf8_lossy(&o.stderr).contains("Slurm's --output cannot carry"), "{o:?}");
    // Refused before the grid is written: no folder is left holding a grid.toml.
    assert!(!inject.exists() && !spaced.exists(), "a refused job script left its grid folder");
    // Quotes, dollars and semicolons are kept as text.
    let odd = tmp.path().join("g'$(id>y);`id>z`");
    ok(&run(&grid_args(&odd, &["--slurm"])));
    let script = read(odd.join("grid.sbatch"));
    assert!(
        script.lines().filter(|l| l.starts_with('#')).all(|l| !l.contains("id>") || l.starts_with("#SBATCH --output=")),
        "{script}"
    );
    let check = std::process::Command::new("bash").arg("-n").arg(odd.join("grid.sbatch")).output().unwrap();
    assert!(check.status.success(), "{check:?}");
    // The program stood in for by echo: the script's one command echoes the folder, as given.
    let echo_script = script.replace(crate::common::BIN, "/bin/echo");
    let stood_in = tmp.path().join("stood-in.sh");
    std::fs::write(&stood_in, echo_script).unwrap();
    let ran = std::process::Command::new("bash")
        .arg(&stood_in)
        .current_dir(tmp.path())
        .env("SLURM_ARRAY_TASK_ID", "0")
        .output()
        .unwrap();
    assert!(ran.status.success(), "{ran:?}");
    assert_eq!(String::from_utf8_lossy(&ran.stdout).trim(), format!("grid --task 0 {}", odd.display()));
    assert!(!tmp.path().join("y").exists() && !tmp.path().join("z").exists());
    // Slurm values are checked for sense, not only for their characters.
    refused_grid(&grid_args(&tmp.path().join("t"), &["--slurm", "--time", "forever"]), "not a Slurm time limit");
    refused_grid(
        &grid_args(&tmp.path().join("t"), &["--slurm", "--cpus-per-task", "0"]),
        "--cpus-per-task must be at least 1",
    );
}

/// A grid.toml whose run folder leaves the grid folder is refused before anything is written.
#[test]
fn a_grid_file_cannot_send_a_run_outside_its_grid() {
    let tmp = tempfile::tempdir().unwrap();
    let folder = tmp.path().join("grid");
    ok(&run(&grid_args(&folder, &["--slurm"])));
    let text = read(folder.join("grid.toml"));
    let f = folder.to_str().unwrap();
    for dir in ["../../escaped", "/tmp/escaped", "a/b", ".."] {
        let hostile = text.replacen("dir = \"naive__min-rounds-1__seed-0\"", &format!("dir = \"{dir}\""), 1);
        assert_ne!(hostile, text);
        std::fs::write(folder.join("grid.toml"), &hostile).unwrap();
        refused_grid(&["grid", f], "not a plain name inside the grid folder");
        refused_grid(&["grid", "--task", "0", f], "not a plain name");
    }
    assert!(!tmp.path().join("escaped").exists() && !Path::new("/tmp/escaped").exists());
}

fn refused_grid<S: AsRef<std::ffi::OsStr> + std::fmt::Debug>(args: &[S], needle: &str) {
    let o = run(args);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && stderr.contains(needle) && !stderr.contains("panicked"), "{args:?}: {stderr}");
}
