//! `iterdiayn-gpu table` on run directories made here, with values worked out by hand.

use std::path::Path;

use crate::common::{ok, run};
use iterdiayn_gpu::config::TrainConfig;

/// A run directory of `method` with `settings` (TOML key, value) over the defaults, 2 rounds of
/// 2, a schedule that left `n` skills active (from 2; baseline: `skills = n`), and the
/// per-skill maximum returns `maxes` (None: never played) in metrics.csv's last row.
fn fake_run(dir: &Path, method: &str, n: usize, maxes: &[Option<f64>], settings: &[(&str, toml::Value)]) {
    std::fs::create_dir_all(dir).unwrap();
    // A whole config, as a run writes it.
    let mut cfg: toml::Table = toml::from_str(&TrainConfig::default().to_toml()).unwrap();
    cfg.insert("method".into(), method.into());
    cfg.insert("max_skills".into(), (maxes.len() as i64).into());
    cfg.insert("episodes".into(), 2.into());
    if method == "baseline" {
        cfg.insert("skills".into(), (n as i64).into());
    }
    for (k, v) in settings {
        cfg.insert(k.to_string(), v.clone());
    }
    std::fs::write(dir.join("config.toml"), toml::to_string(&cfg).unwrap()).unwrap();
    let schedule = if method != "baseline" && n > 2 { format!("1,2,{n}\n") } else { String::new() };
    std::fs::write(dir.join("schedule.csv"), format!("episode,n_before,n_after\n{schedule}")).unwrap();
    let cols: String = (0..maxes.len()).map(|k| format!(",max_return_{k}")).collect();
    let vals: String = maxes.iter().map(|m| format!(",{}", m.map(|v| v.to_string()).unwrap_or_default())).collect();
    let earlier: String = maxes.iter().map(|_| ",-1000").collect();
    // The last row's n_skills is the n its skill was drawn under: the table takes the schedule's.
    let text = format!(
        "episode,copy,skill,n_skills,env_return,length,log_q,disc_accuracy,diverse1,diverse2,env_steps{cols}\n\
         1,0,0,2,0,10,0,0,0,,10{earlier}\n\
         2,0,1,2,0,10,0,0,0,,20{vals}\n"
    );
    std::fs::write(dir.join("metrics.csv"), text).unwrap();
}

fn table(dirs: &[&Path], extra: &[&str]) -> String {
    let mut args: Vec<&str> = vec!["table"];
    args.extend(dirs.iter().map(|d| d.to_str().unwrap()));
    args.extend_from_slice(extra);
    let o = run(&args);
    ok(&o);
    String::from_utf8(o.stdout).unwrap()
}

#[test]
fn table_averages_top1_top3_and_mean_over_seeds_with_their_spread() {
    let d = tempfile::tempdir().unwrap();
    let (a, b, c) = (d.path().join("a"), d.path().join("b"), d.path().join("c"));
    // naive seed A: skills 0..3 active, maxima 5, −1, 2 → top-1 5, top-3 2, average 2.
    fake_run(&a, "naive", 3, &[Some(5.0), Some(-1.0), Some(2.0), Some(99.0)], &[("seed", 0.into())]);
    // naive seed B: 2 skills, 1 and 3 → top-1 3, top-3 2 (both), average 2. Skill 2 is not
    // active, so its 99 does not count; nor does A's skill 3.
    fake_run(&b, "naive", 2, &[Some(1.0), Some(3.0), Some(99.0), None], &[("seed", 1.into())]);
    // baseline: 10, 0, −10, 4 → top-1 10, top-3 14/3, average 1.
    fake_run(&c, "baseline", 4, &[Some(10.0), Some(0.0), Some(-10.0), Some(4.0)], &[]);
    let csv_path = d.path().join("table.csv");
    let md = table(&[&a, &b, &c], &["--csv", csv_path.to_str().unwrap()]);
    assert!(md.starts_with("| env | method | runs | skills | top1 | top3 | average |"), "{md}");
    // Baseline first (the paper's order), then naive: skills 3 and 2, top-1 5 and 3.
    let lines: Vec<&str> = md.lines().collect();
    // One run has no spread to show; two have the sample standard deviation (n − 1), and B's
    // Top-3 of two skills is marked.
    assert_eq!(lines[2], "| bipedal-walker | baseline | 1 | 4.00 | 10.00 | 4.67 | 1.00 |", "{md}");
    assert_eq!(
        lines[3], "| bipedal-walker | naive | 2 | 2.50 ± 0.71 | 4.00 ± 1.41 | 2.00 ± 0.00 * | 2.00 ± 0.00 |",
        "{md}"
    );
    let csv = std::fs::read_to_string(&csv_path).unwrap();
    assert!(csv.starts_with("env,method,runs,stopped_early,skills,skills_std,top1,top1_std,"), "{csv}");
    let row: Vec<f64> = csv.lines().nth(2).unwrap().split(',').skip(2).map(|v| v.parse().unwrap()).collect();
    let half = std::f64::consts::FRAC_1_SQRT_2;
    let want = [2.0, 0.0, 2.5, half, 4.0, 2.0 * half, 2.0, 0.0, 2.0, 0.0, 1.0];
    assert!(row.iter().zip(&want).all(|(a, b)| (a - b).abs() < 1e-12) && row.len() == want.len(), "{csv}");
    // One run: its standard deviation is left empty, not 0.
    let baseline: Vec<&str> = csv.lines().nth(1).unwrap().split(',').collect();
    assert_eq!((baseline[4], baseline[5], baseline[12]), ("4", "", "0"), "{csv}");
}

#[test]
fn table_keeps_environments_and_settings_apart_and_marks_runs_that_stopped_early() {
    let d = tempfile::tempdir().unwrap();
    let runs: Vec<_> = (0..5).map(|i| d.path().join(format!("r{i}"))).collect();
    let maxes = [Some(1.0), Some(2.0), None];
    fake_run(&runs[0], "diverse1", 2, &maxes, &[]);
    fake_run(&runs[1], "diverse1", 2, &maxes, &[("seed", 1.into())]);
    fake_run(&runs[2], "diverse1", 2, &maxes, &[("threshold", 0.3.into())]);
    fake_run(&runs[3], "diverse1", 2, &maxes, &[("env", "hopper".into())]);
    // Set for 10 rounds, stopped after 2.
    fake_run(&runs[4], "diverse1", 2, &maxes, &[("seed", 2.into()), ("episodes", 10.into())]);
    let all: Vec<&Path> = runs.iter().map(|p| p.as_path()).collect();
    let md = table(&all, &[]);
    let rows: Vec<Vec<&str>> = md
        .lines()
        .skip(2)
        .filter(|l| l.starts_with('|'))
        .map(|l| l.trim_matches('|').split('|').map(str::trim).collect())
        .collect();
    let labels: Vec<(&str, &str, &str)> = rows.iter().map(|r| (r[0], r[1], r[2])).collect();
    assert_eq!(
        labels,
        [
            ("bipedal-walker", "diverse1 [episodes=10, threshold=0.7]", "1 (1 stopped early)"),
            ("bipedal-walker", "diverse1 [episodes=2, threshold=0.3]", "1"),
            ("bipedal-walker", "diverse1 [episodes=2, threshold=0.7]", "2"),
            ("hopper", "diverse1", "1"),
        ],
        "{md}"
    );
}

#[test]
fn table_eval_scores_each_skill_of_the_checkpoint() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("r");
    ok(&crate::common::tiny(
        &out,
        &["--envs", "2", "--max-skills", "3", "--episodes", "4", "--max-episode-steps", "15"],
    ));
    // And a run with no checkpoint: named, and its training figures still printed.
    let fake = d.path().join("fake");
    fake_run(&fake, "naive", 2, &[Some(1.0), Some(2.0), None], &[("env", "mountain-car".into())]);
    let o = run(&["table", "--eval", "--eval-episodes", "2", out.to_str().unwrap(), fake.to_str().unwrap()]);
    ok(&o);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains(&format!("not evaluated: {}", fake.display())), "{err}");
    let md = String::from_utf8(o.stdout).unwrap();
    assert!(
        md.lines()
            .nth(3)
            .unwrap()
            .contains("| mountain-car | naive | 1 | 2.00 | 2.00 | 1.50 * | 1.50 | 0 | — | — | — |"),
        "{md}"
    );
    let row: Vec<&str> = md.lines().nth(2).unwrap().trim_matches('|').split('|').map(str::trim).collect();
    assert_eq!(row.len(), 11, "{md}");
    assert_eq!(row[7], "1", "one run evaluated: {md}");
    let mean = |cell: &str| -> f64 { cell.split(" ± ").next().unwrap().parse().unwrap() };
    let (top1, top3, avg) = (mean(row[8]), mean(row[9]), mean(row[10]));
    // Mountain car with 15 steps never reaches the goal: returns are −0.1·Σa², in [−1.5, 0].
    assert!(top1 >= top3 && top3 >= avg - 1e-9 && avg >= -1.5 && top1 <= 0.0, "{md}");
    // Each skill's return: its best is Top-1, its mean the average.
    let o = run(&["table", "--eval", "--eval-episodes", "2", "--per-skill", out.to_str().unwrap()]);
    ok(&o);
    let md = String::from_utf8(o.stdout).unwrap();
    let line = md.lines().find(|l| l.starts_with(&format!("| {} |", out.display()))).unwrap_or_else(|| panic!("{md}"));
    let skills: Vec<f64> = line.trim_matches('|').split('|').skip(1).map(|c| c.trim().parse().unwrap()).collect();
    assert_eq!(skills.len(), 3, "{md}");
    let best = skills.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    assert!((best - top1).abs() < 0.006 && (skills.iter().sum::<f64>() / 3.0 - avg).abs() < 0.006, "{md}");
    // The evaluation episodes' coverage: all skills together cover at least what each does and
    // at most what they do apart; the car's x stays in the cells -2, -1 and 0.
    let coverage = md.split("State coverage").nth(1).unwrap_or_else(|| panic!("no coverage table: {md}"));
    let line = coverage.lines().find(|l| l.starts_with(&format!("| {} |", out.display()))).unwrap();
    let cells: Vec<usize> = line.trim_matches('|').split('|').skip(1).map(|c| c.trim().parse().unwrap()).collect();
    let (all, each) = (cells[0], &cells[1..]);
    assert_eq!(each.len(), 3, "{md}");
    assert!(each.iter().all(|&c| (1..=all).contains(&c)) && all <= each.iter().sum::<usize>() && all <= 3, "{md}");
    // The published code's evaluation: one episode of each skill, actions sampled as in
    // training; the same seed gives the same scores, and they are not the mean actions'.
    let per_skill = |actions: &str| {
        let args = ["table", "--eval", "--eval-episodes", "1", "--eval-actions", actions, "--per-skill"];
        let o = run(&[&args[..], &[out.to_str().unwrap()]].concat());
        ok(&o);
        let md = String::from_utf8(o.stdout).unwrap();
        md.lines().find(|l| l.starts_with(&format!("| {} |", out.display()))).unwrap().to_string()
    };
    let sampled = per_skill("sampled");
    assert_eq!(sampled, per_skill("sampled"));
    assert_ne!(sampled, per_skill("mean"));
}

#[test]
fn table_plot_and_report_refuse_a_folder_that_is_not_a_run_in_one_sentence() {
    let d = tempfile::tempdir().unwrap();
    let (empty, missing) = (d.path().join("empty"), d.path().join("missing"));
    std::fs::create_dir(&empty).unwrap();
    let out = d.path().join("out");
    for (folder, says) in [(&empty, "is neither a run folder nor a grid folder"), (&missing, "does not exist")] {
        let folder = folder.to_str().unwrap();
        for args in [
            &["table", folder][..],
            &["plot", folder, "--out", out.to_str().unwrap()],
            &["report", folder, "--out", out.to_str().unwrap()],
        ] {
            let o = run(args);
            assert_eq!(o.status.code(), Some(1), "{args:?}");
            let err = String::from_utf8_lossy(&o.stderr);
            assert!(err.contains(says) && err.trim().lines().count() == 1, "{args:?}: {err}");
        }
    }
    assert!(!out.exists(), "a refused plot or report made its folder");
}
