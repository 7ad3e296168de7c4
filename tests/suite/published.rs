//! The paper's published runs, as `scripts/published_runs.py` derived them from the runs'
//! TensorBoard logs (docs/reproduction/published): our reference-rules schedules, fed the
//! published runs' own per-episode metrics, make the published runs' every skill count.

use std::path::{Path, PathBuf};

use iterdiayn_gpu::config::Method;
use iterdiayn_gpu::results::published::PublishedRun;
use iterdiayn_gpu::schedule::{RoundRecord, Schedule};

fn published() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/reproduction/published")
}

/// One published run: its folder (as index.json names it), its logged parameters as logged, and
/// the run as the program reads it.
struct Run {
    dir: String,
    params: serde_json::Value,
    run: PublishedRun,
}

impl Run {
    fn param<T: std::str::FromStr>(&self, name: &str) -> T {
        let text = self.params["params"][name].as_str().unwrap_or_else(|| panic!("{}: no {name}", self.dir));
        text.parse().unwrap_or_else(|_| panic!("{}: {name} = {text}", self.dir))
    }
}

fn runs() -> Vec<Run> {
    let index: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(published().join("index.json")).unwrap()).unwrap();
    let runs = index["runs"].as_array().unwrap();
    assert_eq!(runs.len(), 30, "the paper's 30 runs");
    runs.iter()
        .map(|r| {
            let dir = r["dir"].as_str().unwrap().to_string();
            let folder = published().join(&dir);
            let params = serde_json::from_str(&std::fs::read_to_string(folder.join("params.json")).unwrap()).unwrap();
            let run = iterdiayn_gpu::results::published::load(&folder).unwrap();
            Run { dir, params, run }
        })
        .collect()
}

#[test]
fn reference_schedules_on_the_published_metrics_make_every_published_skill_count() {
    for Run { dir, run, .. } in runs() {
        let cfg = run.cfg.schedule_config();
        let mut schedule = Schedule::new(cfg.clone());
        schedule.before_first_episode();
        assert_eq!(run.episodes.len(), 300, "{dir}");
        let mut increments = 0;
        for (e, ep) in run.episodes.iter().enumerate() {
            // The skills in force for episode e + 1, as its check before it left them.
            assert_eq!(schedule.n(), ep.n_skills, "{dir}: episode {} ({cfg:?})", e + 1);
            let rec =
                RoundRecord { episode: e + 1, env_return: ep.env_return, diverse1: ep.diverse1, diverse2: ep.diverse2 };
            increments += schedule.observe(&rec).is_some() as usize;
        }
        if cfg.method != Method::Baseline {
            assert!(increments >= 2, "{dir}: a trace that tests the schedule ({increments} increments)");
        }
    }
}

#[test]
fn the_published_runs_record_their_source_and_settings() {
    let runs = runs();
    for run in &runs {
        assert!(run.params["source"].as_str().unwrap().starts_with("Logs/"));
        assert_eq!(run.param::<usize>("max_n_episodes"), 300, "{}", run.dir);
        assert_eq!(run.param::<usize>("n_hiddens"), 300, "{}", run.dir);
        // Read as our settings, as logged.
        assert_eq!(run.run.cfg.buffer_size, run.param::<usize>("mem_size"), "{}", run.dir);
        assert_eq!(run.run.cfg.max_skills, run.param::<usize>("n_skills"), "{}", run.dir);
    }
    // The walker's replay sizes differ by method, as the plan file gives them.
    let mem = |dir: &str| runs.iter().find(|r| r.dir == dir).unwrap().param::<usize>("mem_size");
    assert_eq!(mem("bipedal-walker/baseline__seed-0"), 100_000);
    assert_eq!(mem("bipedal-walker/naive__seed-0"), 1_000_000);
    assert_eq!(mem("hopper/diverse1__seed-2"), 1_000_000);
}

/// A run of ours at a published run's settings, with metrics that make its figures: `engine`
/// stands for the record of what made it.
fn ours_beside(published_dir: &Path, dir: &Path, engine: &str) {
    use iterdiayn_gpu::run::provenance::Provenance;
    std::fs::create_dir_all(dir).unwrap();
    let run = iterdiayn_gpu::results::published::load(published_dir).unwrap();
    std::fs::write(dir.join("config.toml"), run.cfg.to_toml()).unwrap();
    std::fs::write(dir.join("schedule.csv"), "episode,n_before,n_after\n1,2,3\n").unwrap();
    let made =
        Provenance { engine: engine.into(), ..Provenance::now(run.cfg.env, "cpu (2 GEMM threads, avx2 products)") };
    made.write(dir).unwrap();
    let k = run.cfg.max_skills;
    let cols: String = (0..k).map(|i| format!(",max_return_{i}")).collect();
    let best: String = (0..k).map(|i| if i < 3 { format!(",{}", 10 * (i + 1)) } else { ",".into() }).collect();
    let mut csv = format!("episode,copy,skill,n_skills,env_return,length,log_q,disc_accuracy,diverse1,diverse2,running_log_q,env_steps{cols}\n");
    for e in 1..=3 {
        csv += &format!("{e},0,0,3,1.0,10,-1.0,0.5,2.0,,-0.5,{}{best}\n", 10 * e);
    }
    std::fs::write(dir.join("metrics.csv"), csv).unwrap();
}

#[test]
fn table_and_plot_put_the_published_runs_beside_ours_and_keep_other_makings_apart() {
    let tmp = tempfile::tempdir().unwrap();
    let published_dir = published().join("hopper/naive__seed-0");
    let (ours, other) = (tmp.path().join("ours"), tmp.path().join("other-engine"));
    ours_beside(&published_dir, &ours, "MuJoCo 3.17.0");
    ours_beside(&published_dir, &other, "MuJoCo 9.9.9");
    let dirs = [published_dir.to_str().unwrap(), ours.to_str().unwrap(), other.to_str().unwrap()];
    let o = crate::common::run(&[&["table"], &dirs[..]].concat());
    crate::common::ok(&o);
    let md = String::from_utf8_lossy(&o.stdout);
    let labels: Vec<&str> =
        md.lines().skip(2).filter(|l| l.starts_with('|')).map(|l| l.split('|').nth(2).unwrap().trim()).collect();
    assert_eq!(
        labels,
        [
            "naive (reference) [engine=MuJoCo 3.17.0]",
            "naive (reference) [engine=MuJoCo 9.9.9]",
            "naive (reference) [published]"
        ],
        "{md}"
    );
    // Our two runs differ in what made them: the table says by what.
    let o = crate::common::run(&["table", dirs[1], dirs[2]]);
    let md = String::from_utf8_lossy(&o.stdout);
    assert!(md.contains("naive (reference) [engine=MuJoCo 3.17.0]") && md.contains("[engine=MuJoCo 9.9.9]"), "{md}");
    // The figures draw the published runs as their own curve, where they have the metric.
    let out = tmp.path().join("figs");
    crate::common::ok(&crate::common::run(&[&["plot"], &dirs[..2], &["--out", out.to_str().unwrap()]].concat()));
    let groups = |name: &str| -> std::collections::BTreeSet<String> {
        crate::common::csv_rows(out.join(format!("{name}.csv")))
            .iter()
            .map(|r| r[0].trim_matches('"').to_string())
            .collect()
    };
    let both: std::collections::BTreeSet<String> =
        ["naive (reference)", "naive (reference) [published]"].map(String::from).into();
    // (Drawn with one run of ours, which has nothing to tell apart from another of ours.)
    assert_eq!(groups("running_log_q"), both);
    assert_eq!(groups("skills"), both);
    // Published runs of a method none of ours has are labelled so too.
    let diverse2 = published().join("hopper/diverse2__seed-0");
    let o = crate::common::run(&["table", dirs[1], diverse2.to_str().unwrap()]);
    assert!(String::from_utf8_lossy(&o.stdout).contains("diverse2 (reference) [published]"), "{o:?}");
    // The published runs logged no per-episode log q: no pseudo-reward curve of theirs.
    assert_eq!(groups("pseudo_reward"), ["naive (reference)".to_string()].into());
}

/// The plan files hold the published runs' logged settings: each plan run's settings, as the
/// grid makes them, are the published run's of the same environment, method and seed, in every
/// setting the method reads (the walker's replay sizes and skill caps among them).
#[test]
fn the_paper_plans_are_the_published_runs_settings() {
    use iterdiayn_gpu::config::ignored_by;
    use iterdiayn_gpu::grid::Grid;
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let table = |c: &iterdiayn_gpu::config::TrainConfig| match toml::Value::try_from(c.in_force()) {
        Ok(toml::Value::Table(t)) => t,
        _ => unreachable!(),
    };
    for env in ["hopper", "bipedal-walker"] {
        let grid = Grid::from_plan(&root.join(format!("paper/{env}.toml")), &Default::default(), &[], 1).unwrap();
        assert_eq!(grid.runs.len(), 15, "{env}");
        for run in &grid.runs {
            let method = format!("{:?}", run.method).to_lowercase();
            let dir = published().join(format!("{env}/{method}__seed-{}", run.seed));
            let theirs = table(&iterdiayn_gpu::results::published::load(&dir).unwrap().cfg);
            let ours = table(&run.config);
            let bookkeeping = ["device", "env_threads", "log_every", "checkpoint_every", "no_tensorboard", "out"];
            for (key, value) in &theirs {
                if bookkeeping.contains(&key.as_str()) || ignored_by(run.method).contains(&key.as_str()) {
                    continue;
                }
                assert_eq!(ours.get(key), Some(value), "{env} {}: {key}", run.dir);
            }
        }
    }
}

/// `scripts/reproduction-tables.py`, which writes the document's Tables 1 and 2 from the
/// committed runs, puts in each cell the mean `table` computes for the same runs (ours, the
/// published runs') and the printed figure of `printed.csv`.
#[test]
fn the_reproduction_tables_script_shows_the_means_table_computes() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/reproduction");
    let o = std::process::Command::new("python3")
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/reproduction-tables.py"))
        .args(["--bin", crate::common::BIN])
        .arg(&root)
        .output()
        .expect("python3 runs");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8_lossy(&o.stdout).replace('\u{2212}', "-");
    let printed = crate::common::csv_rows(root.join("published/printed.csv"));
    let mut checked = 0;
    for (env, title) in [("hopper", "Table 1"), ("bipedal-walker", "Table 2")] {
        let section = &text[text.find(title).unwrap_or_else(|| panic!("{title} in {text}"))..];
        for method in ["baseline", "naive", "envinformed", "diverse1", "diverse2"] {
            let row = section.lines().find(|l| l.starts_with(&format!("| {method} | "))).expect("a row per method");
            let cells: Vec<&str> = row.split(" | ").collect();
            // Top-1, Top-3, average: ours / published / printed.
            for (k, figure) in ["top1", "top3", "average"].iter().enumerate() {
                let parts: Vec<&str> = cells[3 + k].trim_end_matches(" |").split(" / ").collect();
                for (side, dirs) in [("runs", &parts[0]), ("published", &parts[1])] {
                    let runs: Vec<_> = (0..3)
                        .map(|s| root.join(side).join(env).join(format!("{method}__seed-{s}")))
                        .filter(|d| d.join("metrics.csv").exists() || d.join("episodes.csv").exists())
                        .collect();
                    if runs.is_empty() {
                        assert_eq!(*dirs, "—", "{env} {method} {side}: no runs, no figure");
                        continue;
                    }
                    let csv = tempfile::NamedTempFile::new().unwrap();
                    let mut args = vec!["table".to_string()];
                    args.extend(runs.iter().map(|d| d.display().to_string()));
                    args.extend(["--csv".into(), csv.path().display().to_string()]);
                    crate::common::ok(&crate::common::run(&args));
                    let table = crate::common::read(csv.path());
                    let rows: Vec<Vec<&str>> = table.lines().map(|l| l.split(',').collect()).collect();
                    let col = rows[0].iter().position(|h| h == figure).unwrap();
                    let mean: f64 = rows[1][col].parse().unwrap();
                    let shown = dirs.split(" ± ").next().unwrap();
                    assert_eq!(shown, format!("{mean:.1}"), "{env} {method} {figure} {side}");
                    checked += 1;
                }
                let want = printed.iter().find(|r| r[0] == env && r[1] == method).expect("a printed row");
                let printed_value: f64 = want[2 + k].parse().unwrap();
                assert_eq!(parts[2], format!("{printed_value:.1}"), "{env} {method} {figure} printed");
            }
        }
    }
    assert!(checked >= 5 * 3 * 2 + 3 * 3, "{checked} cells checked");
}
