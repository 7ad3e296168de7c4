//! `iterdiayn-gpu table` on run directories made here, with values worked out by hand.

use std::path::Path;

use crate::common::{ok, run};
use iterdiayn_gpu::config::TrainConfig;

/// A run directory with a config naming `method` and a metrics.csv whose last row holds
/// `n_skills = n` and the per-skill maximum returns `maxes` (None: never played).
fn fake_run(dir: &Path, method: &str, n: usize, maxes: &[Option<f64>]) {
    std::fs::create_dir_all(dir).unwrap();
    // A whole config, as a run writes it, with the method and skill count set.
    let mut cfg: toml::Table = toml::from_str(&TrainConfig::default().to_toml()).unwrap();
    cfg.insert("method".into(), method.into());
    cfg.insert("max_skills".into(), (maxes.len() as i64).into());
    std::fs::write(dir.join("config.toml"), toml::to_string(&cfg).unwrap()).unwrap();
    let cols: String = (0..maxes.len()).map(|k| format!(",max_return_{k}")).collect();
    let vals: String = maxes.iter().map(|m| format!(",{}", m.map(|v| v.to_string()).unwrap_or_default())).collect();
    let earlier: String = maxes.iter().map(|_| ",-1000").collect();
    let text = format!(
        "episode,copy,skill,n_skills,env_return,length,log_q,disc_accuracy,diverse1,diverse2,env_steps{cols}\n\
         1,0,0,{n},0,10,0,0,0,,10{earlier}\n\
         2,0,1,{n},0,10,0,0,0,,20{vals}\n"
    );
    std::fs::write(dir.join("metrics.csv"), text).unwrap();
}

#[test]
fn table_averages_top1_top3_and_mean_over_seeds() {
    let d = tempfile::tempdir().unwrap();
    let (a, b, c) = (d.path().join("a"), d.path().join("b"), d.path().join("c"));
    // naive seed A: skills 0..3 active, maxima 5, −1, 2 → top-1 5, top-3 2, average 2.
    fake_run(&a, "naive", 3, &[Some(5.0), Some(-1.0), Some(2.0), Some(99.0)]);
    // naive seed B: 2 skills, 1 and 3 → top-1 3, top-3 2 (both), average 2. Skill 2 is not
    // active, so its 99 does not count; nor does A's skill 3.
    fake_run(&b, "naive", 2, &[Some(1.0), Some(3.0), Some(99.0), None]);
    // baseline: 10, 0, −10, 4 → top-1 10, top-3 14/3, average 1.
    fake_run(&c, "baseline", 4, &[Some(10.0), Some(0.0), Some(-10.0), Some(4.0)]);
    let csv_path = d.path().join("table.csv");
    let o = run(&[
        "table",
        a.to_str().unwrap(),
        b.to_str().unwrap(),
        c.to_str().unwrap(),
        "--csv",
        csv_path.to_str().unwrap(),
    ]);
    ok(&o);
    let md = String::from_utf8(o.stdout).unwrap();
    assert!(md.starts_with("| method | runs | skills | top1 | top3 | average |"), "{md}");
    assert!(md.contains("| naive | 2 | 2.50 | 4.00 | 2.00 | 2.00 |"), "{md}");
    assert!(md.contains("| baseline | 1 | 4.00 | 10.00 | 4.67 | 1.00 |"), "{md}");
    let csv = std::fs::read_to_string(&csv_path).unwrap();
    let rows: Vec<Vec<f64>> =
        csv.lines().skip(1).map(|l| l.split(',').skip(1).map(|v| v.parse().unwrap()).collect()).collect();
    assert_eq!(csv.lines().nth(1).unwrap().split(',').next(), Some("baseline"));
    assert_eq!(rows[0][..5], [1.0, 4.0, 10.0, 14.0 / 3.0, 1.0]);
    assert_eq!(rows[1][..5], [2.0, 2.5, 4.0, 2.0, 2.0]);
}

#[test]
fn table_eval_scores_each_skill_of_the_checkpoint() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("r");
    ok(&crate::common::tiny(
        &out,
        &["--envs", "2", "--max-skills", "3", "--episodes", "4", "--max-episode-steps", "15"],
    ));
    let o = run(&["table", "--eval", "--eval-episodes", "2", out.to_str().unwrap()]);
    ok(&o);
    let md = String::from_utf8(o.stdout).unwrap();
    let row: Vec<&str> = md.lines().nth(2).unwrap().trim_matches('|').split('|').map(str::trim).collect();
    assert_eq!(row.len(), 9, "{md}");
    let (top1, top3, avg): (f64, f64, f64) =
        (row[6].parse().unwrap(), row[7].parse().unwrap(), row[8].parse().unwrap());
    // Mountain car with 15 steps never reaches the goal: returns are −0.1·Σa², in [−1.5, 0].
    assert!(top1 >= top3 && top3 >= avg - 1e-9 && avg >= -1.5 && top1 <= 0.0, "{md}");
}

#[test]
fn table_refuses_a_folder_that_is_not_a_run() {
    let d = tempfile::tempdir().unwrap();
    let o = run(&["table", d.path().to_str().unwrap()]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("cannot read the config file") && !err.contains("panicked"), "{err}");
}
