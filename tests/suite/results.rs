//! What a researcher looks at: TensorBoard's own reader sees every scalar of a run under
//! CleanRL's tags, each round's return at its step, and a resumed run's steps once.

use std::path::Path;
use std::process::Command;

use serde_json::Value;

use crate::common::{csv_rows, ok, tiny};

/// The scalars of `dir` as TensorBoard reads them: tag → [(step, value)].
fn tensorboard(dir: &Path) -> serde_json::Map<String, Value> {
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/scripts/read_tensorboard.py");
    let o = Command::new("python3").arg(script).arg(dir).output().expect("python3 runs");
    assert!(
        o.status.success(),
        "TensorBoard's reader failed (scripts/test.sh installs it): {}",
        String::from_utf8_lossy(&o.stderr)
    );
    match serde_json::from_slice(&o.stdout).expect("the reader prints JSON") {
        Value::Object(m) => m,
        other => panic!("not a table of tags: {other}"),
    }
}

fn points(tags: &serde_json::Map<String, Value>, tag: &str) -> Vec<(u64, f64)> {
    let list = tags.get(tag).unwrap_or_else(|| panic!("no {tag} among {:?}", tags.keys().collect::<Vec<_>>()));
    list.as_array().unwrap().iter().map(|p| (p[0].as_u64().unwrap(), p[1].as_f64().unwrap())).collect()
}

#[test]
fn tensorboard_reads_every_round_and_the_losses_under_cleanrls_tags() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    ok(&tiny(&out, &["--log-every", "20"]));
    let tags = tensorboard(&out);
    for tag in ["losses/qf_loss", "losses/actor_loss", "losses/discriminator_loss", "losses/alpha", "charts/SPS"] {
        assert!(!points(&tags, tag).is_empty(), "{tag}");
    }
    // Each round's return at its environment step, as metrics.csv has them (in f32).
    let rows = csv_rows(out.join("metrics.csv"));
    let want: Vec<(u64, f64)> =
        rows.iter().map(|r| (r[10].parse().unwrap(), r[4].parse::<f64>().unwrap() as f32 as f64)).collect();
    assert_eq!(points(&tags, "charts/episodic_return"), want);
    assert_eq!(points(&tags, "rounds/log_q").len(), rows.len());
    // Off when asked.
    let quiet = dir.path().join("quiet");
    ok(&tiny(&quiet, &["--no-tensorboard"]));
    assert!(std::fs::read_dir(&quiet).unwrap().all(|e| !e.unwrap().file_name().to_string_lossy().contains("tfevents")));
}

#[test]
fn a_resumed_run_shows_each_step_once_in_tensorboard() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    // Stopped at its end and trained further: the second event file starts where the checkpoint was.
    ok(&tiny(&out, &["--episodes", "6", "--checkpoint-every", "2"]));
    ok(&crate::common::run(&["train", "--resume", out.to_str().unwrap(), "--episodes", "12"]));
    let files = std::fs::read_dir(&out)
        .unwrap()
        .filter(|e| e.as_ref().unwrap().file_name().to_string_lossy().contains("tfevents"))
        .count();
    assert_eq!(files, 2);
    let returns = points(&tensorboard(&out), "charts/episodic_return");
    let steps: Vec<u64> = returns.iter().map(|p| p.0).collect();
    let rows = csv_rows(out.join("metrics.csv"));
    assert_eq!(rows.len(), 12);
    let want: Vec<u64> = rows.iter().map(|r| r[10].parse().unwrap()).collect();
    assert_eq!(steps, want);
}
