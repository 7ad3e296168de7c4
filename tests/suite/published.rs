//! The paper's published runs, as `scripts/published_runs.py` derived them from the runs'
//! TensorBoard logs (docs/reproduction/published): our reference-rules schedules, fed the
//! published runs' own per-episode metrics, make the published runs' every skill count.

use std::path::{Path, PathBuf};

use iterdiayn_gpu::config::{Method, Rules};
use iterdiayn_gpu::schedule::{RoundRecord, Schedule, ScheduleConfig};

fn published() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/reproduction/published")
}

/// One published run: its logged parameters and its episodes' columns by name.
struct Run {
    dir: String,
    params: serde_json::Value,
    header: Vec<String>,
    rows: Vec<Vec<f64>>,
}

impl Run {
    fn column(&self, name: &str) -> Vec<f64> {
        let i = self.header.iter().position(|h| h == name).unwrap_or_else(|| panic!("{}: no {name}", self.dir));
        self.rows.iter().map(|r| r[i]).collect()
    }

    fn param<T: std::str::FromStr>(&self, name: &str) -> T {
        let text = self.params["params"][name].as_str().unwrap_or_else(|| panic!("{}: no {name}", self.dir));
        text.parse().unwrap_or_else(|_| panic!("{}: {name} = {text}", self.dir))
    }

    /// The published run's schedule in our terms.
    fn schedule_config(&self) -> ScheduleConfig {
        let approach: String = self.param("approach");
        let method = match approach.as_str() {
            "none" => Method::Baseline,
            "naive" => Method::Naive,
            "reward" => Method::Envinformed,
            "diverse1" => Method::Diverse1,
            "diverse2" => Method::Diverse2,
            other => panic!("{}: approach {other}", self.dir),
        };
        let (window, threshold) = match method {
            Method::Diverse2 => {
                (self.param("moving_avg_length_diverse2"), -self.param::<f64>("epsilon_diverse2_threshold"))
            }
            _ => (self.param("moving_avg_length_diverse1"), self.param("epsilon_diverse1_threshold")),
        };
        ScheduleConfig {
            method,
            rules: Rules::Reference,
            start: self.param("n_skills_start"),
            increment: self.param("skill_increment"),
            max: self.param("n_skills"),
            min_rounds: self.param("min_eps_before_inc"),
            min_rounds_mult: self.param("min_eps_before_inc_mult"),
            interval: self.param("interval"),
            window,
            threshold,
        }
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
            let text = std::fs::read_to_string(folder.join("episodes.csv")).unwrap();
            let mut lines = text.lines();
            let header = lines.next().unwrap().split(',').map(String::from).collect();
            let rows = lines.map(|l| l.split(',').map(|x| x.parse().unwrap()).collect()).collect();
            Run { dir, params, header, rows }
        })
        .collect()
}

#[test]
fn reference_schedules_on_the_published_metrics_make_every_published_skill_count() {
    for run in runs() {
        let cfg = run.schedule_config();
        let mut schedule = Schedule::new(cfg.clone());
        schedule.before_first_episode();
        let (n, ret, d1, d2) =
            (run.column("n_skills"), run.column("env_return"), run.column("diverse1"), run.column("diverse2"));
        assert_eq!(n.len(), 300, "{}", run.dir);
        let mut increments = 0;
        for e in 0..n.len() {
            // The skills in force for episode e + 1, as its check before it left them.
            assert_eq!(schedule.n() as f64, n[e], "{}: episode {} ({cfg:?})", run.dir, e + 1);
            let rec = RoundRecord { episode: e + 1, env_return: ret[e], diverse1: d1[e], diverse2: d2[e] };
            increments += schedule.observe(&rec).is_some() as usize;
        }
        if cfg.method != Method::Baseline {
            assert!(increments >= 2, "{}: a trace that tests the schedule ({increments} increments)", run.dir);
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
    }
    // The walker's replay sizes differ by method, as the plan file gives them.
    let mem = |dir: &str| runs.iter().find(|r| r.dir == dir).unwrap().param::<usize>("mem_size");
    assert_eq!(mem("bipedal-walker/baseline__seed-0"), 100_000);
    assert_eq!(mem("bipedal-walker/naive__seed-0"), 1_000_000);
    assert_eq!(mem("hopper/diverse1__seed-2"), 1_000_000);
}
