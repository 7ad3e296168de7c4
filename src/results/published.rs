//! The paper's published runs as `scripts/published_runs.py` writes them (a folder per run with
//! `params.json` and `episodes.csv`), read as runs that `table` and `plot` put beside ours: their
//! logged parameters in our settings' terms, and a record that says they are the published ones.

use std::path::Path;

use crate::config::{Method, Rules, TrainConfig};
use crate::error::{Error, Result};
use crate::run::provenance::Provenance;
use crate::run::tables::Table;

/// The file of a published run's logged parameters.
pub const PARAMS_FILE: &str = "params.json";
/// The file of a published run's episodes.
pub const EPISODES_FILE: &str = "episodes.csv";
/// The program a published run's record names: its label in tables and figures.
pub const PUBLISHED: &str = "published";

/// One episode of a published run, as logged.
#[derive(Debug, Clone, PartialEq)]
pub struct Episode {
    /// The skill played.
    pub skill: usize,
    /// Skills in force.
    pub n_skills: usize,
    /// The episode's return.
    pub env_return: f64,
    /// The published "Running logq(z|s)".
    pub running_log_q: f64,
    /// The Diverse1 metric.
    pub diverse1: f64,
    /// The Diverse2 metric (0 where the method does not compute it).
    pub diverse2: f64,
}

/// A published run: its settings in our terms, its record, and its episodes.
#[derive(Debug, Clone)]
pub struct PublishedRun {
    /// The logged parameters as our settings (reference rules: the published code).
    pub cfg: TrainConfig,
    /// Says the run is the published one, and which commit of the paper's repository added it.
    pub provenance: Provenance,
    /// Every episode, in order.
    pub episodes: Vec<Episode>,
}

/// Whether `dir` holds a published run.
pub fn is_published(dir: &Path) -> bool {
    dir.join(PARAMS_FILE).is_file() && dir.join(EPISODES_FILE).is_file()
}

/// Read the published run in `dir`.
pub fn load(dir: &Path) -> Result<PublishedRun> {
    let path = dir.join(PARAMS_FILE);
    let bad = |what: &Path, why: String| {
        Error::Config(format!("{} is not a published run's file this version reads: {why}", what.display()))
    };
    let text = crate::files::read_text(&path).map_err(Error::io("read", &path))?;
    let record: serde_json::Value = serde_json::from_str(&text).map_err(|e| bad(&path, e.to_string()))?;
    let p = &record["params"];
    let text_of = |name: &str| p[name].as_str().ok_or_else(|| bad(&path, format!("it has no parameter {name}")));
    let num = |name: &str| -> Result<f64> {
        text_of(name)?.parse::<f64>().map_err(|_| bad(&path, format!("{name} is not a number")))
    };
    let count = |name: &str| -> Result<usize> {
        let x = num(name)?;
        (x >= 0.0 && x.fract() == 0.0).then_some(x as usize).ok_or_else(|| bad(&path, format!("{name} is not a count")))
    };
    let method = match text_of("approach")? {
        "none" => Method::Baseline,
        "naive" => Method::Naive,
        "reward" => Method::Envinformed,
        "diverse1" => Method::Diverse1,
        "diverse2" => Method::Diverse2,
        other => return Err(bad(&path, format!("its approach {other:?} is none of the paper's"))),
    };
    let env = match text_of("env_name")? {
        "Hopper-v3" => "hopper",
        "BipedalWalker-v3" => "bipedal-walker",
        other => other,
    };
    let (window, threshold) = match method {
        Method::Diverse2 => (count("moving_avg_length_diverse2")?, -num("epsilon_diverse2_threshold")?),
        _ => (count("moving_avg_length_diverse1")?, num("epsilon_diverse1_threshold")?),
    };
    let d = TrainConfig::default();
    let n_skills = count("n_skills")?;
    let cfg = TrainConfig {
        env: iterdiayn_envs::EnvId::named(env)?,
        envs: 1,
        method,
        rules: Rules::Reference,
        // The published baseline plays n_skills_start skills throughout.
        skills: if method == Method::Baseline { count("n_skills_start")? } else { d.skills },
        start_skills: count("n_skills_start")?,
        skill_increment: count("skill_increment")?,
        max_skills: n_skills,
        min_rounds: count("min_eps_before_inc")?,
        min_rounds_mult: num("min_eps_before_inc_mult")?,
        interval: count("interval")?,
        window: Some(window),
        threshold: Some(threshold),
        episodes: count("max_n_episodes")?,
        seed: count("seed")? as u64,
        hidden: count("n_hiddens")?,
        batch: count("batch_size")?,
        lr: num("lr")?,
        alpha: num("alpha")?,
        gamma: num("gamma")?,
        tau: num("tau")?,
        buffer_size: count("mem_size")?,
        max_episode_steps: Some(count("max_episode_len")?),
        ..d
    }
    .in_force();
    let provenance = Provenance {
        program: PUBLISHED.into(),
        commit: record["commit"].as_str().unwrap_or(crate::run::provenance::UNKNOWN).into(),
        engine: format!("gym {} (the published code's)", text_of("env_name")?),
        ..Provenance::default()
    };
    let t = Table::read(&dir.join(EPISODES_FILE), "a published run's file this version reads")?;
    let col = |name: &str| t.column(name);
    let cols = [
        col("skill")?,
        col("n_skills")?,
        col("env_return")?,
        col("running_log_q")?,
        col("diverse1")?,
        col("diverse2")?,
    ];
    let episodes = (0..t.rows.len())
        .map(|i| {
            let v: Vec<f64> = cols.iter().map(|&j| t.number(i, j)).collect::<Result<_>>()?;
            Ok(Episode {
                skill: v[0] as usize,
                n_skills: v[1] as usize,
                env_return: v[2],
                running_log_q: v[3],
                diverse1: v[4],
                diverse2: v[5],
            })
        })
        .collect::<Result<Vec<_>>>()?;
    if episodes.is_empty() || episodes.iter().any(|e| e.skill >= cfg.max_skills) {
        return Err(t.bad("it has no episodes, or one plays a skill past n_skills"));
    }
    Ok(PublishedRun { cfg, provenance, episodes })
}

impl PublishedRun {
    /// Each skill's best return over the episodes it played (None for a skill never played),
    /// after each episode: the paper's per-skill maximum, as our `max_return_<k>` columns hold it.
    pub fn max_returns(&self) -> Vec<Vec<Option<f64>>> {
        let mut best = vec![None; self.cfg.max_skills];
        self.episodes
            .iter()
            .map(|e| {
                let b: &mut Option<f64> = &mut best[e.skill];
                *b = Some(b.map_or(e.env_return, |x: f64| x.max(e.env_return)));
                best.clone()
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_published_run_reads_as_its_settings_and_its_skills_best_returns() {
        let dir =
            Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/reproduction/published/bipedal-walker/diverse2__seed-1");
        let run = load(&dir).unwrap();
        assert_eq!((run.cfg.env.name(), run.cfg.method, run.cfg.seed), ("bipedal-walker", Method::Diverse2, 1));
        assert_eq!((run.cfg.max_skills, run.cfg.buffer_size, run.cfg.threshold), (20, 1_000_000, Some(0.05)));
        assert_eq!((run.cfg.window, run.cfg.min_rounds_mult, run.cfg.max_episode_steps), (Some(30), 1.0, Some(1000)));
        assert_eq!(run.provenance.program, PUBLISHED);
        assert_eq!(run.episodes.len(), 300);
        let best = run.max_returns();
        let last = best.last().unwrap();
        for (k, b) in last.iter().enumerate() {
            let played: Vec<f64> = run.episodes.iter().filter(|e| e.skill == k).map(|e| e.env_return).collect();
            assert_eq!(*b, played.iter().copied().reduce(f64::max), "skill {k}");
        }
        assert!(!is_published(dir.parent().unwrap()));
    }
}
