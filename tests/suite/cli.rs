//! Whole-CLI runs: smoke runs, determinism, repeating a run from its config, and bad input.

use std::path::Path;
use std::process::{Command, Output};

use iterdiayn_gpu::backend::CpuBackend;
use iterdiayn_gpu::run::checkpoint;

use crate::common::{ok, read, run, tiny, tiny_args, BIN};

#[test]
fn train_writes_every_run_output() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    ok(&tiny(&out, &["--seed", "4"]));
    let metrics = read(out.join("metrics.csv"));
    let mut lines = metrics.lines();
    let header = lines.next().unwrap();
    for col in [
        "episode",
        "skill",
        "n_skills",
        "env_return",
        "length",
        "log_q",
        "disc_accuracy",
        "diverse1",
        "diverse2",
        "running_log_q",
        "coverage",
        "max_return_0",
    ] {
        assert!(header.split(',').any(|c| c == col), "metrics.csv lacks {col}: {header}");
    }
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 6, "one row per round");
    for (i, r) in rows.iter().enumerate() {
        assert_eq!(r[0], (i + 1).to_string());
        assert_eq!(r[5], "25", "episodes are truncated at the step limit");
        let acc: f64 = r[7].parse().unwrap();
        assert!((0.0..=1.0).contains(&acc));
        assert!(r[2].parse::<usize>().unwrap() < 3);
    }
    // Mountain-car's car stays within [-1.2, 0.6]: at most the cells -2, -1 and 0 of x, and the
    // count never falls.
    let col = header.split(',').position(|c| c == "coverage").unwrap();
    let coverage: Vec<usize> = rows.iter().map(|r| r[col].parse().unwrap()).collect();
    assert!(coverage.windows(2).all(|w| w[0] <= w[1]) && (1..=3).contains(&coverage[5]), "{coverage:?}");
    let log = read(out.join("log.jsonl"));
    let last_metrics = log
        .lines()
        .rev()
        .map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap())
        .find(|v| v.get("losses/critic").is_some())
        .expect("a log line with losses");
    for key in ["losses/actor", "losses/discriminator", "charts/sps", "charts/n_skills"] {
        assert!(last_metrics.get(key).is_some(), "log.jsonl lacks {key}");
    }
    let cfg = iterdiayn_gpu::config::TrainConfig::load(&out.join("config.toml")).unwrap();
    assert_eq!(cfg.seed, 4);
    let (agent, state) = checkpoint::load(&CpuBackend::<f32>::new(), &out).unwrap();
    assert_eq!(state.rounds, 6);
    assert_eq!(agent.cfg.hidden, 16);
    assert!(state.updates > 0);
}

#[test]
fn card_form_without_subcommand_trains() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("card");
    let o = run(&[
        "--envs",
        "4",
        "--method",
        "diverse1",
        "--episodes",
        "5",
        "--max-episode-steps",
        "20",
        "--hidden",
        "16",
        "--batch",
        "16",
        "--out",
        out.to_str().unwrap(),
    ]);
    ok(&o);
    assert_eq!(read(out.join("metrics.csv")).lines().count(), 6);
}

#[test]
fn one_seed_gives_one_run_whatever_the_thread_count() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b, c) = (dir.path().join("a"), dir.path().join("b"), dir.path().join("c"));
    ok(&tiny(&a, &["--seed", "9", "--env-threads", "2"]));
    ok(&tiny(&b, &["--seed", "9", "--env-threads", "2"]));
    ok(&tiny(&c, &["--seed", "9", "--env-threads", "1"]));
    let ma = read(a.join("metrics.csv"));
    assert_eq!(ma, read(b.join("metrics.csv")), "two runs with one seed differ");
    assert_eq!(ma, read(c.join("metrics.csv")), "1 and 2 environment threads differ");
    let d = dir.path().join("d");
    ok(&tiny(&d, &["--seed", "10"]));
    assert_ne!(ma, read(d.join("metrics.csv")), "another seed gives the same run");
}

#[test]
fn runs_side_by_side_are_the_runs_their_seeds_give_alone() {
    let dir = tempfile::tempdir().unwrap();
    // Schedules that move the runs' skill counts apart: new best returns, and the spread of
    // the skills' sampled actions (each run's pass padded to the most skills any run has).
    let methods: [&[&str]; 2] = [
        &["--method", "envinformed", "--min-rounds", "2", "--episodes", "24"],
        &["--method", "diverse2", "--rules", "reference", "--window", "2", "--min-rounds", "2", "--episodes", "24"],
    ];
    for (m, method) in methods.iter().enumerate() {
        let together = dir.path().join(format!("together-{m}"));
        let o = tiny(&together, &[&method[..], &["--runs", "3", "--seed", "5"]].concat());
        ok(&o);
        // Progress counts the rounds of all three runs, and says so.
        assert!(String::from_utf8_lossy(&o.stderr).contains("round 72/72 over 3 runs"), "{o:?}");
        let mut schedules = Vec::new();
        for seed in ["5", "6", "7"] {
            let alone = dir.path().join(format!("alone-{m}-{seed}"));
            ok(&tiny(&alone, &[&method[..], &["--seed", seed]].concat()));
            let side = together.join(format!("seed-{seed}"));
            for file in ["metrics.csv", "schedule.csv", "checkpoint.safetensors", "checkpoint.json", "config.toml"] {
                let (a, b) = (std::fs::read(alone.join(file)).unwrap(), std::fs::read(side.join(file)).unwrap());
                assert!(a == b, "{method:?} seed {seed}: {file} differs between the run alone and beside others");
            }
            schedules.push(read(alone.join("schedule.csv")));
        }
        assert!(schedules.iter().any(|s| s != &schedules[0]), "{method:?}: the runs' schedules never moved apart");
        // A run's saved config repeats it alone.
        let again = dir.path().join(format!("again-{m}"));
        let config = together.join("seed-6").join("config.toml");
        ok(&run(&["train", "--config", config.to_str().unwrap(), "--out", again.to_str().unwrap()]));
        assert_eq!(read(again.join("metrics.csv")), read(together.join("seed-6").join("metrics.csv")));
    }
}

#[test]
fn checkpoints_on_the_way_leave_the_run_unchanged_and_survive_a_stop() {
    let dir = tempfile::tempdir().unwrap();
    let (every, end_only) = (dir.path().join("every"), dir.path().join("end-only"));
    ok(&tiny(&every, &["--checkpoint-every", "2", "--seed", "3"]));
    ok(&tiny(&end_only, &["--checkpoint-every", "0", "--seed", "3"]));
    assert_eq!(read(every.join("metrics.csv")), read(end_only.join("metrics.csv")));
    // Every tensor the same (the state beside them names its own --checkpoint-every).
    let (a, b) = (
        std::fs::read(every.join("checkpoint.safetensors")).unwrap(),
        std::fs::read(end_only.join("checkpoint.safetensors")).unwrap(),
    );
    let (a, b) =
        (safetensors::SafeTensors::deserialize(&a).unwrap(), safetensors::SafeTensors::deserialize(&b).unwrap());
    let mut names = a.names();
    names.sort();
    assert_eq!(names.len(), b.names().len());
    for name in names {
        assert!(a.tensor(name).unwrap().data() == b.tensor(name).unwrap().data(), "{name}");
    }
    let events = |p: &Path, kind: &str| -> Vec<u64> {
        read(p.join("log.jsonl"))
            .lines()
            .map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap())
            .filter(|v| v["event"] == kind)
            .map(|v| v["rounds"].as_u64().unwrap())
            .collect()
    };
    // Rounds 2 and 4 passed on the way (three copies end together, so at 3 and 6); 6 is the end.
    assert_eq!(events(&every, "checkpoint"), vec![3]);
    assert!(events(&end_only, "checkpoint").is_empty());
    // A long run stopped once it has written a checkpoint: the checkpoint loads, and the rounds
    // it counts are in metrics.csv.
    let stopped = dir.path().join("stopped");
    let args = tiny_args(&stopped, &["--episodes", "1000000", "--checkpoint-every", "3"]);
    let mut child = Command::new(BIN).args(args).stderr(std::process::Stdio::null()).spawn().unwrap();
    let started = std::time::Instant::now();
    while std::fs::read_to_string(stopped.join("log.jsonl")).map_or(true, |l| !l.contains("\"checkpoint\"")) {
        assert!(started.elapsed().as_secs() < 120, "no checkpoint within two minutes");
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let (_, state) = checkpoint::load(&CpuBackend::<f32>::new(), &stopped).unwrap();
    assert!(state.rounds >= 3);
    assert!(read(stopped.join("metrics.csv")).lines().count() > state.rounds, "rounds of the checkpoint are saved");
}

#[test]
fn config_file_repeats_a_run_and_flags_override_it() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b, c) = (dir.path().join("a"), dir.path().join("b"), dir.path().join("c"));
    ok(&tiny(&a, &["--seed", "2", "--gamma", "0.95"]));
    let cfg = a.join("config.toml");
    ok(&run(&["train", "--config", cfg.to_str().unwrap(), "--out", b.to_str().unwrap()]));
    assert_eq!(read(a.join("metrics.csv")), read(b.join("metrics.csv")));
    assert_eq!(read(a.join("config.toml")), read(b.join("config.toml")));
    ok(&run(&[
        "train",
        "--config",
        cfg.to_str().unwrap(),
        "--out",
        c.to_str().unwrap(),
        "--seed",
        "3",
        "--episodes",
        "2",
    ]));
    let c_cfg = iterdiayn_gpu::config::TrainConfig::load(&c.join("config.toml")).unwrap();
    assert_eq!((c_cfg.seed, c_cfg.episodes, c_cfg.gamma, c_cfg.hidden), (3, 2, 0.95, 16));
}

/// A failed command: non-zero exit, no panic, one line of error that contains `needle`.
fn refused(o: &Output, needle: &str) {
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "accepted, stderr: {err}");
    assert!(!err.contains("panicked"), "panicked: {err}");
    assert!(err.contains(needle), "error does not mention {needle:?}: {err}");
}

/// A value outside a flag's names, or one that a parser of the project's own refuses, is one
/// line naming the flag, where clap's own refusal was a block of five or six lines.
#[test]
fn a_value_a_flag_does_not_take_is_refused_in_one_line() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("x");
    let o = out.to_str().unwrap();
    let cases: [(&[&str], &str); 6] = [
        (
            &["train", "--method", "", "--out", o],
            "--method takes one of baseline, naive, envinformed, diverse1, diverse2, not ''",
        ),
        (
            &["bench", "--cpu-product", "avx", "--seconds", "0"],
            "--cpu-product takes one of avx512, avx2, matrixmultiply, not 'avx'",
        ),
        (
            &["table", o, "--eval-actions", "mea"],
            "--eval-actions takes one of mean, sampled, not 'mea' (did you mean 'mean'?)",
        ),
        (&["train", "--device", "tpu", "--out", o], "--device takes one of auto, gpu, cpu, not 'tpu'"),
        (
            &["train", "--env", "moon-car", "--out", o],
            "--env: unknown environment 'moon-car'; known environments: bipedal-walker,",
        ),
        (&["finetune", o, "--skill", "first", "--out", o], "--skill: 'first' is neither a skill number nor 'best'"),
    ];
    for (args, said) in cases {
        let r = run(args);
        let err = String::from_utf8_lossy(&r.stderr);
        assert_eq!(r.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.starts_with(&format!("error: {said}")) && err.trim_end().lines().count() == 1, "{args:?}: {err}");
        assert!(!out.exists(), "{args:?} made {}", out.display());
    }
}

#[test]
fn bad_input_is_one_clear_sentence_and_a_failure() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("x");
    let o = out.to_str().unwrap();
    refused(&run(&["train", "--env", "moon-car", "--out", o]), "unknown environment 'moon-car'");
    refused(
        &run(&["train", "--method", "smart", "--out", o]),
        "--method takes one of baseline, naive, envinformed, diverse1, diverse2, not 'smart'",
    );
    refused(&run(&["train", "--envs", "0", "--out", o]), "--envs must be at least 1");
    refused(&run(&["train", "--runs", "0", "--out", o]), "--runs must be at least 1");
    refused(&run(&["train", "--lr", "-0.001", "--out", o]), "--lr must be a positive number");
    // Numbers far from one are shown as they would be typed, not in hundreds of digits.
    refused(&run(&["train", "--gamma", "1e300", "--out", o]), "--gamma 1e300 does not fit a 32-bit float");
    refused(&run(&["train", "--lr", "1e-50", "--out", o]), "--lr 1e-50 does not fit a 32-bit float");
    // Not a number at all is said as such, not as a number too large for 32 bits.
    refused(&run(&["train", "--tau", "nan", "--out", o]), "--tau must lie in (0, 1], not NaN");
    refused(&run(&["train", "--gamma", "NaN", "--out", o]), "--gamma must lie in [0, 1], not NaN");
    refused(&run(&["train", "--batch", "512", "--buffer-size", "100", "--out", o]), "larger than --buffer-size");
    refused(&run(&["train", "--skills", "1", "--out", o]), "--skills must be at least 2");
    // Zero skills too is under two, not under one.
    refused(&run(&["train", "--skills", "0", "--out", o]), "--skills must be at least 2");
    refused(
        &run(&["train", "--method", "naive", "--start-skills", "0", "--out", o]),
        "--start-skills must be at least 2",
    );
    // A value that is not a number of the flag's kind is said in words, not in the standard
    // library parser's ("invalid digit found in string", "invalid float literal").
    for (args, said) in [
        (["train", "--envs", "1.5"], "--envs takes a whole number, 0 or more, not '1.5'"),
        (["train", "--envs", "99999999999999999999999"], "--envs 99999999999999999999999 is too large a number for it"),
        // A negative number is a value of the flag before it, not a flag of its own.
        (["train", "--envs", "-1"], "--envs takes a whole number, 0 or more, not '-1'"),
        (["plot", "--smooth", "-2"], "--smooth takes a whole number, 0 or more, not '-2'"),
        (["grid", "--seeds", "0..3"], "--seeds takes a whole number, 0 or more, not '0..3'"),
        (["train", "--lr", "fast"], "--lr takes a number, not 'fast'"),
        (["bench", "--seconds", ""], "--seconds takes a number, not ''"),
    ] {
        let o = run(&args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert_eq!(err.trim(), format!("error: {said}").trim_end(), "{args:?}");
    }
    // With no adapter to be found (none for DX12 on this platform), --device gpu says so.
    let no_gpu =
        Command::new(BIN).args(["train", "--device", "gpu", "--out", o]).env("WGPU_BACKEND", "dx12").output().unwrap();
    refused(&no_gpu, "use --device cpu");
    refused(&run(&["train", "--config", "/nonexistent/config.toml", "--out", o]), "cannot read the config file");
    let garbage = dir.path().join("garbage.toml");
    std::fs::write(&garbage, "envs = \"many\"\n").unwrap();
    refused(&run(&["train", "--config", garbage.to_str().unwrap(), "--out", o]), "is not valid");
    let unknown = dir.path().join("unknown.toml");
    std::fs::write(&unknown, "learning_speed = 3\n").unwrap();
    refused(&run(&["train", "--config", unknown.to_str().unwrap(), "--out", o]), "unknown field");
    // An output path below a regular file cannot be created.
    let file = dir.path().join("file");
    std::fs::write(&file, "x").unwrap();
    refused(&run(&["train", "--out", file.join("run").to_str().unwrap()]), "cannot create the run directory");
    refused(&run(&["train", "--out", file.to_str().unwrap()]), "is a file, not a folder");
    assert_eq!(read(&file), "x", "a refused run changed the file it was given as --out");
    assert!(!out.exists(), "a refused run wrote its directory");
}

/// Every command that writes a folder of outputs refuses a file in its place in words, and leaves
/// the file as it was.
#[test]
fn a_file_given_as_an_output_folder_is_refused_by_every_command() {
    let dir = tempfile::tempdir().unwrap();
    let r = dir.path().join("r");
    ok(&crate::common::tiny(&r, &[]));
    let (r, file) = (r.to_str().unwrap(), dir.path().join("file"));
    std::fs::write(&file, "x").unwrap();
    let f = file.to_str().unwrap();
    for args in [
        vec!["plot", r, "--out", f],
        vec!["report", r, "--out", f],
        vec!["render", r, "--skill", "0", "--out", f],
        vec!["rollout", "--env", "mountain-car", "--policy", "zero", "--render", f],
    ] {
        let o = run(&args);
        refused(&o, &format!("cannot create {f}: it is a file, not a folder"));
        assert_eq!(String::from_utf8_lossy(&o.stderr).lines().count(), 1, "{args:?}");
        assert_eq!(read(&file), "x", "{args:?} changed the file it was given");
    }
}

#[test]
fn an_existing_run_is_never_overwritten() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    ok(&tiny(&out, &[]));
    let before = read(out.join("metrics.csv"));
    refused(&tiny(&out, &["--seed", "1"]), "already holds a run");
    assert_eq!(before, read(out.join("metrics.csv")));
    assert!(out.join("checkpoint.safetensors").exists());
    // Runs side by side are refused as a whole when one of their folders holds a run, before
    // any folder is made.
    let side = dir.path().join("side");
    ok(&tiny(&side.join("seed-6"), &["--seed", "6"]));
    refused(&tiny(&side, &["--runs", "2", "--seed", "5"]), "seed-6 already holds a run");
    assert!(!side.join("seed-5").exists(), "a refused run made another run's folder");
}

#[test]
fn corrupt_checkpoints_are_reported_not_loaded() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    ok(&tiny(&out, &[]));
    let be = CpuBackend::<f32>::new();
    std::fs::write(out.join("checkpoint.safetensors"), b"not a tensor file").unwrap();
    let err = checkpoint::load(&be, &out).err().expect("a corrupt checkpoint is refused").to_string();
    assert!(err.contains("is not a usable checkpoint"), "{err}");
    // A file of the two gone is named, and so is a folder with neither.
    std::fs::remove_file(out.join("checkpoint.json")).unwrap();
    let err = checkpoint::load(&be, &out).err().expect("a checkpoint without its state is refused").to_string();
    assert!(err.contains("checkpoint.json is missing beside") && err.contains("checkpoint.safetensors"), "{err}");
    std::fs::remove_file(out.join("checkpoint.safetensors")).unwrap();
    let o = run(&["rollout", "--checkpoint", out.to_str().unwrap(), "--skill", "0"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success()
            && err.contains("holds no checkpoint yet (a run writes its first after --checkpoint-every rounds)"),
        "{err}"
    );
}

/// A byte flipped inside a tensor (the file still parses, the value is still finite) is refused
/// by the tensor's name, by `load`, by `--resume` and by `rollout --checkpoint`, and the run's
/// files are left as they were.
#[test]
fn a_flipped_byte_in_a_tensor_is_refused_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    ok(&tiny(&out, &[]));
    let path = out.join("checkpoint.safetensors");
    let mut bytes = std::fs::read(&path).unwrap();
    // The last byte of the file is the high byte of the last tensor's last value (safetensors
    // orders tensors by name; little-endian f32): flipping its lowest bit keeps it finite.
    let header = u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize;
    assert!(bytes.len() > 8 + header);
    let last = bytes.len() - 2;
    bytes[last] ^= 0x01;
    std::fs::write(&path, &bytes).unwrap();
    let err = checkpoint::load(&CpuBackend::<f32>::new(), &out).err().expect("refused").to_string();
    assert!(err.contains("does not match its checksum") && err.contains("tensor "), "{err}");
    let metrics = read(out.join("metrics.csv"));
    let r = out.to_str().unwrap();
    refused(&run(&["train", "--resume", r, "--episodes", "9"]), "does not match its checksum");
    refused(&run(&["rollout", "--checkpoint", r, "--skill", "0"]), "does not match its checksum");
    assert_eq!(read(out.join("metrics.csv")), metrics);
    assert_eq!(std::fs::read(&path).unwrap(), bytes);
}

/// `--resume` with a setting that would change what the run computes is refused, naming each
/// setting with its old and new value, and the run's files are left as they were.
#[test]
fn a_resume_that_changes_the_run_names_what_changed() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    ok(&tiny(&out, &[]));
    let metrics = read(out.join("metrics.csv"));
    let r = out.to_str().unwrap();
    refused(
        &run(&["train", "--resume", r, "--episodes", "9", "--gamma", "0.9"]),
        "but --gamma (0.99 → 0.9) differs from it;",
    );
    let o = run(&["train", "--resume", r, "--episodes", "9", "--gamma", "0.9", "--seed", "7"]);
    refused(&o, "(0.99 → 0.9)");
    refused(&o, "(0 → 7) differ from it;");
    assert_eq!(read(out.join("metrics.csv")), metrics);
}

/// Copies that end their episodes together can finish rounds past --episodes; those are held
/// back from metrics.csv until the run trains on. A resume that asks for no more than the run
/// has finished says how many rounds it finished and how many metrics.csv holds, and one past
/// them writes the held rounds and trains on.
#[test]
fn a_finished_run_says_how_many_of_its_rounds_metrics_csv_holds() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    // Three copies whose episodes all last 25 steps end together: rounds 4, 5 and 6 at once.
    ok(&tiny(&out, &["--episodes", "4"]));
    let r = out.to_str().unwrap();
    let rows = |dir: &Path| read(dir.join("metrics.csv")).lines().count() - 1;
    assert_eq!(rows(&out), 4, "metrics.csv holds the rounds asked for");
    refused(
        &run(&["train", "--resume", r, "--episodes", "5"]),
        "has finished 6 rounds (4 of them in metrics.csv; the other 2 ended beside its last and are written when it \
         trains on); give --episodes above 6",
    );
    assert_eq!(rows(&out), 4, "a refused resume writes nothing");
    ok(&run(&["train", "--resume", r, "--episodes", "7"]));
    assert_eq!(rows(&out), 7);
}

/// A run's config.toml edited by hand after its checkpoint was written is refused on resume as
/// what it is: another environment or size is named with both values (not blamed on the
/// build), and a value no run could be made with (a NaN) is named with its file, not shown as a
/// change from itself. The run's files are left as they were.
#[test]
fn a_config_toml_edited_after_its_checkpoint_is_named_on_resume() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    ok(&tiny(&out, &[]));
    let r = out.to_str().unwrap();
    let config = out.join("config.toml");
    let original = read(&config);
    let metrics = read(out.join("metrics.csv"));
    let edit = |key: &str, value: &str| {
        let lines: Vec<String> = original
            .lines()
            .map(|l| if l.starts_with(&format!("{key} = ")) { format!("{key} = {value}") } else { l.to_string() })
            .collect();
        assert_ne!(lines.join("\n") + "\n", original, "config.toml has a line for {key}");
        std::fs::write(&config, lines.join("\n") + "\n").unwrap();
    };
    edit("env", "\"hopper\"");
    let o = run(&["train", "--resume", r, "--episodes", "9"]);
    refused(&o, &format!("config.toml no longer holds the settings the checkpoint in {r} was trained with"));
    assert!(!String::from_utf8_lossy(&o.stderr).contains("device:"), "refused before a device is chosen");
    refused(&o, "--env (\"mountain-car\" in the checkpoint, \"hopper\" in the file)");
    edit("hidden", "64");
    refused(&run(&["train", "--resume", r, "--episodes", "9"]), "--hidden (16 in the checkpoint, 64 in the file)");
    edit("tau", "nan");
    refused(&run(&["train", "--resume", r, "--episodes", "9"]), "config.toml: --tau must lie in (0, 1], not NaN");
    assert_eq!(read(out.join("metrics.csv")), metrics);
    std::fs::write(&config, &original).unwrap();
    ok(&run(&["train", "--resume", r, "--episodes", "9"]));
}

/// A weights file copied in from another run (of another size) is refused on resume as a
/// checkpoint whose two files are not one save's, not as a config.toml edited since: the
/// settings the copied file records are another run's, and putting config.toml "back" to them
/// would only meet the same refusal. The run's files are left as they were.
#[test]
fn a_weights_file_from_another_run_is_refused_as_such_on_resume() {
    let dir = tempfile::tempdir().unwrap();
    let (mine, other) = (dir.path().join("mine"), dir.path().join("other"));
    ok(&tiny(&mine, &[]));
    ok(&tiny(&other, &["--hidden", "24"]));
    let weights = "checkpoint.safetensors";
    std::fs::copy(other.join(weights), mine.join(weights)).unwrap();
    let metrics = read(mine.join("metrics.csv"));
    let o = run(&["train", "--resume", mine.to_str().unwrap(), "--episodes", "9"]);
    refused(
        &o,
        "checkpoint.json is not a usable checkpoint: it does not match the state recorded in checkpoint.safetensors",
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!err.contains("no longer holds the settings"), "blamed on config.toml: {err}");
    assert_eq!(read(mine.join("metrics.csv")), metrics);
}

#[test]
fn bench_prints_one_json_object() {
    let o = run(&[
        "bench",
        "--env",
        "mountain-car",
        "--envs",
        "4",
        "--hidden",
        "16",
        "--batch",
        "16",
        "--seconds",
        "0.2",
        "--json",
    ]);
    ok(&o);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("one JSON object");
    for key in
        ["device", "env", "envs", "batch", "hidden", "env_steps_per_sec", "updates_per_sec", "loop_steps_per_sec"]
    {
        assert!(v.get(key).is_some(), "bench JSON lacks {key}");
    }
    assert!(v["updates_per_sec"].as_f64().unwrap() > 0.0);
    // Timed on a trained agent, and saying so.
    assert_eq!(v["warmup_steps"], 5000);
    assert!(v["timed_state"].as_str().unwrap().contains("after 5000 environment steps"), "{v}");
    let short = ["--envs", "2", "--hidden", "8", "--batch", "8", "--seconds", "0.1", "--warmup-steps", "300"];
    // On the CPU: the products' share of the GEMM threads' time, and the rate were they all.
    let cpu = run(&[&["bench", "--env", "mountain-car", "--device", "cpu", "--json"][..], &short[..]].concat());
    ok(&cpu);
    let c: serde_json::Value = serde_json::from_slice(&cpu.stdout).expect("one JSON object");
    let share = c["cpu_products"]["share"].as_f64().expect("cpu_products.share");
    assert!(share > 0.0 && share <= 1.0, "{c}");
    assert!(c["cpu_products"]["products_per_update"].as_f64().unwrap() >= 1.0, "{c}");
    // On the widest tile this processor runs, unless asked for another kernel.
    use iterdiayn_gpu::backend::cpu::ProductKernel;
    assert_eq!(c["cpu_product"], ProductKernel::chosen().name(), "{c}");
    let asked = run(&[
        &["bench", "--env", "mountain-car", "--device", "cpu", "--json", "--cpu-product", "matrixmultiply"][..],
        &short[..],
    ]
    .concat());
    ok(&asked);
    let m: serde_json::Value = serde_json::from_slice(&asked.stdout).expect("one JSON object");
    assert_eq!(m["cpu_product"], "matrixmultiply", "{m}");
    assert!(m["device"].as_str().unwrap().contains("matrixmultiply products"), "{m}");
    for kernel in ProductKernel::ALL.into_iter().filter(|kernel| !kernel.available()) {
        refused(
            &run(&["bench", "--device", "cpu", "--cpu-product", kernel.name()]),
            &format!("--cpu-product {}: this machine cannot run the {} products", kernel.name(), kernel.name()),
        );
    }
    let alone = c["cpu_products"]["updates_per_sec_products_alone"].as_f64().unwrap();
    assert!(alone >= c["updates_per_sec"].as_f64().unwrap(), "{c}");
    // The processor's multiply-add peak where it has the tile's vectors: far above the speed of
    // these tiny products (8×2×8 and the like: a few hundred multiply-adds, half a tile's row),
    // and so the updates its peak would allow above those its products' speed allows.
    let peak = &c["cpu_products"]["fma_peak_gflops_per_thread"];
    if ProductKernel::Avx2Tile.available() {
        assert!(peak.as_f64().unwrap() > c["cpu_products"]["gflops_per_thread"].as_f64().unwrap(), "{c}");
        let share = c["cpu_products"]["products_share_of_fma_peak"].as_f64().unwrap();
        assert!(share > 0.0 && share < 1.0, "{c}");
        assert!(c["cpu_products"]["updates_per_sec_products_at_fma_peak"].as_f64().unwrap() > alone, "{c}");
        // The threads at once: some multiply-adds on each, and no thread above a thread's peak
        // (by more than this shared machine's noise).
        let at_once = c["cpu_products"]["fma_peak_gflops_all_threads_at_once"].as_f64().unwrap();
        let threads = c["cpu_products"]["threads"].as_f64().unwrap();
        assert!(at_once > 0.0 && at_once < 1.5 * threads * peak.as_f64().unwrap(), "{c}");
    } else {
        assert!(peak.is_null() && c["cpu_products"]["fma_peak_gflops_all_threads_at_once"].is_null(), "{c}");
    }
    // The widest tile's own peak is the processor's: no narrower one is reported beside it. The
    // AVX2 tile on an AVX-512 machine has one, its 256-bit vectors' peak: some multiply-adds, and
    // not above the 512-bit vectors' (by more than the noise), with the updates it would allow.
    assert!(c["cpu_products"]["kernel_fma_peak_gflops_per_thread"].is_null(), "{c}");
    if ProductKernel::Avx512Tile.available() {
        let avx2 = run(&[
            &["bench", "--env", "mountain-car", "--device", "cpu", "--json", "--cpu-product", "avx2"][..],
            &short[..],
        ]
        .concat());
        ok(&avx2);
        let a: serde_json::Value = serde_json::from_slice(&avx2.stdout).expect("one JSON object");
        let (narrow, wide) =
            (&a["cpu_products"]["kernel_fma_peak_gflops_per_thread"], &a["cpu_products"]["fma_peak_gflops_per_thread"]);
        assert!(narrow.as_f64().unwrap() > 0.0 && narrow.as_f64().unwrap() < 1.5 * wide.as_f64().unwrap(), "{a}");
        assert!(a["cpu_products"]["updates_per_sec_products_at_kernel_peak"].as_f64().unwrap() > 0.0, "{a}");
    }
    // Each shape's share of the products' time, together all of it; and the first layer's
    // product among them (the discriminator's, 8 rows of mountain car's 2 observations: 8×2×8).
    let shapes = c["cpu_products"]["by_shape"].as_array().expect("cpu_products.by_shape");
    let total: f64 = shapes.iter().map(|s| s["share"].as_f64().unwrap()).sum();
    assert!((total - 1.0).abs() < 1e-6, "{c}");
    assert!(
        shapes.iter().any(|s| s["shape"] == "8×2×8"
            && !s["b_transposed"].as_bool().unwrap()
            && (s["calls_per_update"].as_f64().unwrap() - 1.0).abs() < 0.05),
        "{c}"
    );
    let table = run(&[&["bench"][..], &short[..]].concat());
    ok(&table);
    let table = String::from_utf8_lossy(&table.stdout);
    // The default environment's (BipedalWalker's 24 observations) discriminator layer among the
    // products by shape.
    assert!(table.contains("| updates_per_sec |") && table.contains("| 8×24×8 (A·B) |"), "{table}");
    // Updates of three runs side by side; kernel times only where there is a GPU.
    let three = run(&[&["bench"][..], &short[..], &["--runs", "3", "--json"][..]].concat());
    ok(&three);
    let v: serde_json::Value = serde_json::from_slice(&three.stdout).expect("one JSON object");
    assert_eq!(v["runs"], 3);
    refused(&run(&["bench", "--runs", "0"]), "--runs must be at least 1");
    refused(&run(&["bench", "--device", "cpu", "--kernels"]), "--kernels times GPU kernels, but the device is the cpu");
    refused(
        &run(&["bench", "--device", "cpu", "--gpu-product", "tiled"]),
        "--gpu-product chooses a GPU kernel, but the device is the cpu",
    );
}

#[cfg(feature = "mujoco")]
#[test]
fn trains_on_hopper() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("hopper");
    let o = run(&[
        "train",
        "--env",
        "hopper",
        "--envs",
        "4",
        "--method",
        "diverse2",
        "--episodes",
        "6",
        "--hidden",
        "16",
        "--batch",
        "16",
        "--max-episode-steps",
        "40",
        "--out",
        out.to_str().unwrap(),
    ]);
    ok(&o);
    let metrics = read(out.join("metrics.csv"));
    assert_eq!(metrics.lines().count(), 7);
    // Hopper's healthy reward alone gives about 1 per step.
    let first: Vec<&str> = metrics.lines().nth(1).unwrap().split(',').collect();
    let (ret, len): (f64, f64) = (first[4].parse().unwrap(), first[5].parse().unwrap());
    assert!(ret > 0.3 * len && ret < 3.0 * len, "return {ret} over {len} steps");
}

/// A start state drawn with a noise no simulation can hold: on Hopper at 1e300 its observations
/// are not finite at the first reset; on Ant at 100 they are finite but past what MuJoCo's
/// integrator holds, so MuJoCo resets the simulation in the first step, and training stops there,
/// before the reset simulation's states reach the replay buffer (where they would pass for the
/// environment's). Either refusal names the noise, not the learning rate, and leaves no
/// checkpoint behind it; `rollout` refuses Ant's noise in one sentence.
#[cfg(feature = "mujoco")]
#[test]
fn a_reset_noise_past_what_the_simulation_holds_is_named_as_the_cause() {
    let dir = tempfile::tempdir().unwrap();
    for (env, noise, found) in [
        ("hopper", "1e300", "a reset's observation is"),
        ("ant", "100", "the physics met a state it could not simulate in copy 0's episode (ant: "),
    ] {
        let out = dir.path().join(env);
        let args = ["train", "--env", env, "--reset-noise", noise, "--envs", "2", "--episodes", "2"];
        let o = run(&[&args[..], &["--hidden", "16", "--batch", "16", "--out", out.to_str().unwrap()]].concat());
        refused(&o, found);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(&format!("(--reset-noise {noise}) is more than")) && !err.contains("--lr"), "{err}");
        assert!(!out.join("checkpoint.safetensors").exists());
    }
    let o = run(&["rollout", "--env", "ant", "--policy", "zero", "--reset-noise", "100"]);
    refused(
        &o,
        "--reset-noise 100 is more than ant's simulation can hold: in step 1 of episode 0, a value of its state",
    );
    // The environment's own noise trains.
    let out = dir.path().join("ant-own-noise");
    let args = ["train", "--env", "ant", "--envs", "2", "--episodes", "2", "--max-episode-steps", "20"];
    ok(&run(&[&args[..], &["--hidden", "16", "--batch", "16", "--out", out.to_str().unwrap()]].concat()));
}

/// The MuJoCo build runs wherever it is copied: its run path names no folder of the checkout, only
/// places relative to the binary. Copied into a fresh `bin/` with the checkout's library out of
/// reach, it does not start and the loader names the library; with the library in
/// `../lib/iterdiayn-gpu` (where `setup-mujoco.sh --install PREFIX` puts it), or beside it, it
/// runs Hopper.
#[cfg(feature = "mujoco")]
#[test]
fn the_mujoco_build_runs_hopper_wherever_it_is_copied_with_its_library() {
    let dir = tempfile::tempdir().unwrap();
    let bin = dir.path().join("prefix/bin");
    std::fs::create_dir_all(&bin).unwrap();
    let exe = bin.join("iterdiayn-gpu");
    std::fs::copy(crate::common::BIN, &exe).unwrap();
    let hopper = |exe: &std::path::Path| {
        std::process::Command::new(exe)
            .args(["rollout", "--env", "hopper", "--policy", "random", "--max-episode-steps", "20", "--json"])
            .env_remove("LD_LIBRARY_PATH")
            .output()
            .unwrap()
    };
    let missing = hopper(&exe);
    assert!(!missing.status.success());
    assert!(String::from_utf8_lossy(&missing.stderr).contains("libmujoco.so.3.17.0"), "{missing:?}");
    let library = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(".mujoco/lib/libmujoco.so.3.17.0");
    let installed = dir.path().join("prefix/lib/iterdiayn-gpu");
    std::fs::create_dir_all(&installed).unwrap();
    std::fs::copy(&library, installed.join("libmujoco.so.3.17.0")).unwrap();
    let o = hopper(&exe);
    ok(&o);
    assert!(String::from_utf8_lossy(&o.stdout).contains("\"length\""), "{o:?}");
    // Beside the binary, in a folder of its own.
    let alone = dir.path().join("alone");
    std::fs::create_dir_all(&alone).unwrap();
    std::fs::copy(crate::common::BIN, alone.join("iterdiayn-gpu")).unwrap();
    std::fs::copy(&library, alone.join("libmujoco.so.3.17.0")).unwrap();
    ok(&hopper(&alone.join("iterdiayn-gpu")));
}

#[cfg(not(feature = "mujoco"))]
#[test]
fn hopper_without_mujoco_says_how_to_get_it() {
    let dir = tempfile::tempdir().unwrap();
    let o = run(&["train", "--env", "hopper", "--out", dir.path().join("h").to_str().unwrap()]);
    refused(&o, "scripts/setup-mujoco.sh");
}

#[test]
fn a_plain_run_starts_quietly_and_says_which_device_it_uses() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("r");
    // No runtime folder, as on a headless machine or under a batch system.
    let o = std::process::Command::new(BIN)
        .args(tiny_args(&out, &["--device", "auto"]))
        .env_remove("XDG_RUNTIME_DIR")
        .output()
        .unwrap();
    ok(&o);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!err.lines().any(|l| l.starts_with("error")), "{err}");
    assert_eq!(err.lines().filter(|l| l.starts_with("device: ")).count(), 1, "{err}");
    // Progress lines without a terminal: rounds, steps, and never a NaN return.
    let progress: Vec<&str> = err.lines().filter(|l| l.contains(" round ")).collect();
    assert!(!progress.is_empty() && progress.iter().all(|l| l.contains("steps=") && !l.contains("NaN")), "{err}");
}

#[test]
fn help_lists_the_environments_this_build_has() {
    for args in [&["train", "--help"][..], &["--help"], &["bench", "--help"], &["rollout", "--help"]] {
        let o = run(args);
        ok(&o);
        let help = String::from_utf8_lossy(&o.stdout);
        let walker = if cfg!(feature = "box2d") { "Box2D 2.3, as PyPI's box2d 2.3.10" } else { "rapier2d" };
        assert_eq!(iterdiayn_envs::WALKER_ENGINE, walker);
        for (env, id) in
            [("bipedal-walker", "BipedalWalker-v3"), ("bipedal-walker-hardcore", "BipedalWalkerHardcore-v3")]
        {
            let listed = format!("{env} ({id}, {walker})");
            assert!(help.contains(&listed), "{args:?} lacks {listed}: {help}");
        }
        assert!(help.contains("mountain-car (MountainCarContinuous-v0, plain Rust)"), "{help}");
        assert_eq!(help.contains("need --features box2d"), !cfg!(feature = "box2d"), "{help}");
        let mujoco = [
            ("hopper", "Hopper-v3"),
            ("half-cheetah", "HalfCheetah-v5"),
            ("ant", "Ant-v5"),
            ("walker2d", "Walker2d-v5"),
            ("swimmer", "Swimmer-v5"),
            ("humanoid", "Humanoid-v5"),
        ];
        for (env, id) in mujoco {
            let listed = format!("{env} ({id}, MuJoCo 3.17)");
            assert_eq!(help.contains(&listed), cfg!(feature = "mujoco"), "{args:?}, {listed}: {help}");
        }
        if !cfg!(feature = "mujoco") {
            assert!(help.contains("the MuJoCo suite (half-cheetah, ant, walker2d, swimmer, humanoid) need a build with --features mujoco"), "{help}");
        }
    }
}

/// One sentence, a failure, and no folder left where the refused run would have been.
fn refused_leaving_nothing(args: &[&str], out: &Path, needle: &str) {
    let o = run(args);
    refused(&o, needle);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(err.lines().filter(|l| l.starts_with("error:")).count(), 1, "{err}");
    assert!(!out.exists(), "{args:?} left {}", out.display());
}

#[test]
fn hostile_counts_are_refused_before_anything_is_made() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let train = |extra: &[&'static str]| -> Vec<String> { tiny_args(&out, extra) };
    for (extra, needle) in [
        (vec!["--seed", "9223372036854775808"], "2^63"),
        (vec!["--seed", "9223372036854775807", "--runs", "2"], "the last run's seed"),
        (vec!["--envs", "1000000000"], "--envs 1000000000 is above 65536"),
        (vec!["--hidden", "100000000"], "--hidden 100000000 is above 65536"),
        // Within the bounds, beyond the machine's memory.
        (vec!["--envs", "60000"], "needs about"),
        (vec!["--hidden", "65536"], "needs about"),
        (vec!["--buffer-size", "1000000000000"], "needs about"),
        (vec!["--env-threads", "500"], "more than the 3 environment copies"),
    ] {
        let a = train(&extra);
        let started = std::time::Instant::now();
        refused_leaving_nothing(&a.iter().map(String::as_str).collect::<Vec<_>>(), &out, needle);
        assert!(started.elapsed().as_secs() < 20, "{extra:?} took {:?} to be refused", started.elapsed());
    }
    // Negative values are values, not flags.
    ok(&tiny(&out, &["--method", "diverse1", "--threshold", "-1"]));
    assert_eq!(iterdiayn_gpu::config::TrainConfig::load(&out.join("config.toml")).unwrap().threshold, Some(-1.0));
}

#[cfg(feature = "gpu")]
#[test]
fn a_run_that_fails_at_start_removes_its_folder() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    // Fits the machine's memory but not one buffer of the software adapter: refused by the
    // replay buffer, after the folder was made.
    let a = tiny_args(&out, &["--device", "gpu", "--env", "bipedal-walker", "--buffer-size", "40000000"]);
    refused_leaving_nothing(&a.iter().map(String::as_str).collect::<Vec<_>>(), &out, "--buffer-size");
}

#[test]
fn config_files_must_name_every_setting_and_say_where_they_are_wrong() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    ok(&tiny(&out, &[]));
    let saved = read(out.join("config.toml"));
    let without_env: String = saved.lines().filter(|l| !l.starts_with("env ")).map(|l| format!("{l}\n")).collect();
    let partial = dir.path().join("partial.toml");
    std::fs::write(&partial, without_env).unwrap();
    let again = dir.path().join("again");
    refused_leaving_nothing(
        &["train", "--config", partial.to_str().unwrap(), "--out", again.to_str().unwrap()],
        &again,
        "lacks env",
    );
    let broken = dir.path().join("broken.toml");
    std::fs::write(&broken, saved.replacen("envs = 3", "envs = = 3", 1)).unwrap();
    let line = saved.lines().position(|l| l.starts_with("envs =")).unwrap() + 1;
    let o = run(&["train", "--config", broken.to_str().unwrap(), "--out", again.to_str().unwrap()]);
    refused(&o, &format!("at line {line}, column"));
    // A value of the wrong kind is said in words, not in the names of Rust's types.
    for (from, to, said) in [
        ("envs = 3", "envs = \"three\"", "invalid type: string \"three\", expected a whole number, 0 or more"),
        ("envs = 3", "envs = -3", "invalid value: integer `-3`, expected a whole number, 0 or more"),
        ("tau = 0.005", "tau = \"small\"", "invalid type: string \"small\", expected a number"),
    ] {
        assert!(saved.contains(from), "config.toml has {from}");
        std::fs::write(&broken, saved.replacen(from, to, 1)).unwrap();
        let o = run(&["train", "--config", broken.to_str().unwrap(), "--out", again.to_str().unwrap()]);
        refused(&o, said);
        assert!(!String::from_utf8_lossy(&o.stderr).contains("usize"), "no Rust type named");
    }
}

#[test]
fn the_final_checkpoint_counts_the_rounds_metrics_csv_holds() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    // Three copies end together at rounds 3 and 6: round 6 ends past --episodes 5.
    ok(&tiny(&out, &["--episodes", "5"]));
    let (_, state) = checkpoint::load(&CpuBackend::<f32>::new(), &out).unwrap();
    assert_eq!(read(out.join("metrics.csv")).lines().count() - 1, 5);
    assert_eq!(state.rounds, 5);
    assert_eq!(state.resume.unwrap().run.rounds, 6, "the resume state keeps the sixth for a longer run");
}

/// What a save into `old` stopped after the weights' rename and before the JSON's leaves there, the
/// save being `new`'s checkpoint: `new`'s weights, `old`'s JSON, and `new`'s JSON waiting beside it.
fn stop_between_renames(old: &Path, new: &Path) {
    std::fs::copy(new.join("checkpoint.safetensors"), old.join("checkpoint.safetensors")).unwrap();
    std::fs::write(old.join("checkpoint.json.tmp"), read(new.join("checkpoint.json"))).unwrap();
}

#[test]
fn a_checkpoint_stopped_between_its_two_renames_loads_as_the_new_one() {
    let dir = tempfile::tempdir().unwrap();
    let (old, new) = (dir.path().join("old"), dir.path().join("new"));
    ok(&tiny(&old, &[]));
    ok(&tiny(&new, &["--seed", "7"]));
    let be = CpuBackend::<f32>::new();
    stop_between_renames(&old, &new);
    let (_, got) = checkpoint::load(&be, &old).expect("the interrupted save loads");
    let (_, want) = checkpoint::load(&be, &new).unwrap();
    assert_eq!(serde_json::to_value(&got).unwrap(), serde_json::to_value(&want).unwrap());
    // Resume's check of the pair, made before the settings are compared, takes it too.
    checkpoint::check_pair(&old).expect("the interrupted save is one save's pair");
    // Without the waiting JSON the pair is refused, as an edited one is, by both.
    std::fs::remove_file(old.join("checkpoint.json.tmp")).unwrap();
    let err = checkpoint::load(&be, &old).err().expect("weights beside another run's JSON are refused").to_string();
    assert!(err.contains("does not match"), "{err}");
    assert_eq!(checkpoint::check_pair(&old).err().map(|e| e.to_string()), Some(err));
}

#[test]
fn a_grid_counts_the_rounds_of_a_save_stopped_between_its_renames() {
    use iterdiayn_gpu::grid::{status, RunStatus};
    let dir = tempfile::tempdir().unwrap();
    let (old, new) = (dir.path().join("old"), dir.path().join("new"));
    ok(&tiny(&old, &[]));
    ok(&tiny(&new, &["--episodes", "9"]));
    assert_eq!(status(&old, 9), RunStatus::Stopped(6));
    // The save of round 9 stopped after the weights' rename: the JSON in place says 6.
    stop_between_renames(&old, &new);
    assert_eq!(status(&old, 9), RunStatus::Finished, "the weights hold 9 rounds");
    assert_eq!(status(&old, 12), RunStatus::Stopped(9));
    // A first save stopped there has no JSON in place at all: it loads, and counts, as the new one.
    std::fs::remove_file(old.join("checkpoint.json")).unwrap();
    let (_, state) = checkpoint::load(&CpuBackend::<f32>::new(), &old).expect("the interrupted first save loads");
    assert_eq!(state.rounds, 9);
    assert_eq!(status(&old, 12), RunStatus::Stopped(9));
    std::fs::remove_file(old.join("checkpoint.safetensors")).unwrap();
    std::fs::remove_file(old.join("checkpoint.json.tmp")).unwrap();
    assert_eq!(status(&old, 12), RunStatus::Fresh, "no checkpoint left");
}

#[test]
fn edited_or_non_finite_checkpoints_are_refused_on_load() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    ok(&tiny(&out, &[]));
    let be = CpuBackend::<f32>::new();
    let json = read(out.join("checkpoint.json"));
    for (from, to) in
        [("\"n_skills\": 3", "\"n_skills\": 99"), ("\"env\": \"mountain-car\"", "\"env\": \"bipedal-walker\"")]
    {
        assert!(json.contains(from), "{from}");
        std::fs::write(out.join("checkpoint.json"), json.replacen(from, to, 1)).unwrap();
        let err = checkpoint::load(&be, &out).err().expect("an edited checkpoint is refused").to_string();
        assert!(err.contains("does not match"), "{err}");
        // table --eval names the run it cannot evaluate, and why.
        let o = run(&["table", "--eval", out.to_str().unwrap()]);
        assert!(String::from_utf8_lossy(&o.stderr).contains("does not match"), "{o:?}");
    }
    std::fs::write(out.join("checkpoint.json"), &json).unwrap();
    checkpoint::load(&be, &out).expect("the checkpoint as written loads");
    // The first value of the first tensor's data made NaN.
    let path = out.join("checkpoint.safetensors");
    let mut bytes = std::fs::read(&path).unwrap();
    let header = u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize;
    bytes[8 + header..8 + header + 4].copy_from_slice(&f32::NAN.to_le_bytes());
    std::fs::write(&path, bytes).unwrap();
    let err = checkpoint::load(&be, &out).err().expect("NaN weights are refused").to_string();
    assert!(err.contains("holds NaN"), "{err}");
}

#[test]
fn bench_rollout_and_table_refuse_what_they_cannot_use() {
    for seconds in ["NaN", "0", "-1", "inf"] {
        refused(&run(&["bench", "--env", "mountain-car", "--seconds", seconds]), "--seconds must be");
    }
    let dir = tempfile::tempdir().unwrap();
    let actions = dir.path().join("actions.csv");
    std::fs::write(&actions, "act_0\n0.5\n-0.5\n").unwrap();
    let a = actions.to_str().unwrap();
    refused(&run(&["rollout", "--env", "mountain-car", "--actions", a, "--out", a]), "already exists");
    assert_eq!(read(&actions), "act_0\n0.5\n-0.5\n", "the actions file is untouched");
    let traj = dir.path().join("traj.csv");
    ok(&run(&["rollout", "--env", "mountain-car", "--actions", a, "--out", traj.to_str().unwrap()]));
    refused(
        &run(&["rollout", "--env", "mountain-car", "--actions", a, "--out", traj.to_str().unwrap()]),
        "already exists",
    );
    std::fs::write(&actions, "0.5\nNaN\n").unwrap();
    refused(&run(&["rollout", "--env", "mountain-car", "--actions", a]), "line 2: an action that is not finite");
    // table: a trailing blank line is fine, a return that is not finite is not.
    let out = dir.path().join("run");
    ok(&tiny(&out, &[]));
    let metrics = read(out.join("metrics.csv"));
    std::fs::write(out.join("metrics.csv"), format!("{metrics}\n")).unwrap();
    ok(&run(&["table", out.to_str().unwrap()]));
    let mut lines: Vec<String> = metrics.lines().map(String::from).collect();
    let last = lines.pop().unwrap();
    let mut cells: Vec<&str> = last.split(',').collect();
    let header: Vec<&str> = lines[0].split(',').collect();
    let k = header.iter().position(|h| *h == "max_return_0").unwrap();
    cells[k] = "inf";
    lines.push(cells.join(","));
    std::fs::write(out.join("metrics.csv"), lines.join("\n") + "\n").unwrap();
    refused(&run(&["table", out.to_str().unwrap()]), "max_return_0 is inf");
}

/// Every count passes through one table of bounds: the values that panicked, aborted on
/// allocation or hung (2^63 − 1, 1e300) get one sentence and exit 1 from every subcommand that
/// takes them, and the same flag's zero is refused everywhere alike.
#[test]
fn every_count_has_one_bound_on_every_subcommand() {
    let dir = tempfile::tempdir().unwrap();
    let run_dir = dir.path().join("run");
    ok(&tiny(&run_dir, &[]));
    let (r, out) = (run_dir.to_str().unwrap(), dir.path().join("out"));
    let o = out.to_str().unwrap();
    let big = "9223372036854775807";
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (vec!["bench", "--env", "mountain-car", "--hidden", big], "--hidden 9223372036854775807 is above 65536"),
        (vec!["bench", "--env", "mountain-car", "--batch", big], "--batch"),
        (vec!["bench", "--env", "mountain-car", "--max-skills", big], "--max-skills"),
        // Bench's skill count is its --max-skills, not train's --skills.
        (vec!["bench", "--env", "mountain-car", "--max-skills", "1"], "--max-skills must be at least 2, not 1"),
        (vec!["bench", "--env", "mountain-car", "--runs", big], "--runs"),
        (vec!["bench", "--env", "mountain-car", "--envs", big], "--envs"),
        (vec!["bench", "--env", "mountain-car", "--env-threads", big], "--env-threads"),
        (
            vec!["bench", "--env", "mountain-car", "--updates-per-step", "1e300"],
            "--updates-per-step 1e300 is above 1024",
        ),
        (vec!["train", "--env", "mountain-car", "--updates-per-step", big, "--out", o], "--updates-per-step"),
        (vec!["rollout", "--env", "mountain-car", "--episodes", big], "--episodes"),
        (vec!["table", "--eval", "--eval-episodes", big, r], "--eval-episodes"),
        (vec!["grid", "--seeds", "18446744073709551615", "--out", o], "2^63 − 1"),
        (
            vec!["rollout", "--env", "mountain-car", "--max-episode-steps", "0"],
            "--max-episode-steps must be at least 1",
        ),
        (vec!["render", r, "--out", o, "--max-episode-steps", "0"], "--max-episode-steps must be at least 1"),
        (vec!["report", r, "--out", o, "--max-episode-steps", "0"], "--max-episode-steps must be at least 1"),
        (vec!["plot", r, "--out", o, "--smooth", "0"], "--smooth must be at least 1"),
        (vec!["report", r, "--out", o, "--smooth", "0"], "--smooth must be at least 1"),
    ];
    for (args, needle) in cases {
        let o = run(&args);
        refused(&o, needle);
        assert_eq!(o.status.code(), Some(1), "{args:?}");
    }
    assert!(!out.exists(), "a refused command wrote its --out");
    // A folder that holds files but no run is not taken as a run's folder.
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("notes.txt"), "mine").unwrap();
    refused(&tiny(&out, &[]), "holds files but no run");
    assert_eq!(std::fs::read_dir(&out).unwrap().count(), 1);
}
