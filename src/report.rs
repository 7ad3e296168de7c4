//! `iterdiayn-gpu table`: the paper's results table from run directories.
//!
//! Per method: Top-1, Top-3 and the average of the per-skill maximum training returns (the last
//! row of each run's metrics.csv), each averaged over the runs given. With `--eval`, each skill
//! of each run's final checkpoint is also evaluated with mean actions and tabulated the same way.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::backend::CpuBackend;
use crate::config::{Rules, TrainConfig};
use crate::error::{Error, Result};
use crate::eval::{evaluate, Policy};
use crate::run::checkpoint;

/// Top-1, Top-3 and mean of a set of per-skill returns.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Summary {
    /// The best skill's return.
    pub top1: f64,
    /// The mean of the three best (of all, when fewer).
    pub top3: f64,
    /// The mean over all skills.
    pub average: f64,
}

impl Summary {
    /// Summarise per-skill returns.
    pub fn of(returns: &[f64]) -> Result<Self> {
        if returns.is_empty() {
            return Err(Error::Config("a run has no skill with a return yet".into()));
        }
        let mut r = returns.to_vec();
        r.sort_by(|a, b| b.total_cmp(a));
        let top = &r[..r.len().min(3)];
        Ok(Self {
            top1: r[0],
            top3: top.iter().sum::<f64>() / top.len() as f64,
            average: r.iter().sum::<f64>() / r.len() as f64,
        })
    }

    fn mean(all: &[Summary]) -> Summary {
        let n = all.len() as f64;
        Summary {
            top1: all.iter().map(|s| s.top1).sum::<f64>() / n,
            top3: all.iter().map(|s| s.top3).sum::<f64>() / n,
            average: all.iter().map(|s| s.average).sum::<f64>() / n,
        }
    }
}

/// What one run directory contributes.
#[derive(Debug, Clone)]
pub struct RunResult {
    /// The folder.
    pub dir: PathBuf,
    /// The method's label (method, and the rules when they are the reference's).
    pub label: String,
    /// Skills active at the end.
    pub n_skills: usize,
    /// Per-skill maximum training returns.
    pub train: Summary,
    /// Per-skill mean evaluation returns, when evaluated.
    pub eval: Option<Summary>,
}

/// Read one run's config and the last row of its metrics.csv.
pub fn read_run(dir: &Path) -> Result<RunResult> {
    let cfg = TrainConfig::load(&dir.join("config.toml"))?;
    let path = dir.join("metrics.csv");
    let text = std::fs::read_to_string(&path).map_err(Error::io("read", &path))?;
    let bad = |why: &str| Error::Config(format!("{} is not a metrics file of this program: {why}", path.display()));
    // Blank lines (a trailing one, say) hold no round.
    let mut lines = text.lines().filter(|l| !l.trim().is_empty());
    let header: Vec<&str> = lines.next().ok_or_else(|| bad("it is empty"))?.split(',').collect();
    let last: Vec<&str> = lines.next_back().ok_or_else(|| bad("it has no rounds"))?.split(',').collect();
    if last.len() != header.len() {
        return Err(bad("its last row is cut short"));
    }
    let col = |name: &str| header.iter().position(|h| *h == name).ok_or_else(|| bad(&format!("no {name} column")));
    let n_skills: usize = last[col("n_skills")?].parse().map_err(|_| bad("n_skills is not a number"))?;
    let mut returns = Vec::new();
    for k in 0..n_skills {
        let v = last[col(&format!("max_return_{k}"))?];
        if !v.is_empty() {
            let x = v.parse::<f64>().map_err(|_| bad(&format!("max_return_{k} is not a number")))?;
            if !x.is_finite() {
                return Err(bad(&format!("max_return_{k} is {x}, not a finite return")));
            }
            returns.push(x);
        }
    }
    let mut label = format!("{:?}", cfg.method).to_lowercase();
    if cfg.rules == Rules::Reference {
        label.push_str(" (reference)");
    }
    Ok(RunResult { dir: dir.to_path_buf(), label, n_skills, train: Summary::of(&returns)?, eval: None })
}

/// Evaluate every skill of the run's final checkpoint with mean actions.
pub fn eval_run(run: &mut RunResult, episodes: usize, seed: u64) -> Result<()> {
    let be = CpuBackend::<f32>::new();
    let (agent, state) = checkpoint::load(&be, &run.dir)?;
    let cfg = &state.config;
    let skills = cfg.skill_count(state.n_skills);
    let evals = evaluate(
        &be,
        &agent,
        &cfg.env,
        cfg.env_options(),
        cfg.max_episode_steps,
        skills,
        episodes,
        Policy::Mean,
        seed,
    )?;
    let means: Vec<f64> = evals.iter().map(|e| e.mean_return()).collect();
    run.eval = Some(Summary::of(&means)?);
    Ok(())
}

/// One row of the table: a method over its runs.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    /// Method label.
    pub label: String,
    /// Runs averaged.
    pub runs: usize,
    /// Mean final number of skills.
    pub skills: f64,
    /// Training returns, averaged over runs.
    pub train: Summary,
    /// Evaluation returns, averaged over runs.
    pub eval: Option<Summary>,
}

/// Group runs by method and average each group.
pub fn rows(runs: &[RunResult]) -> Vec<Row> {
    let mut groups: BTreeMap<&str, Vec<&RunResult>> = BTreeMap::new();
    for r in runs {
        groups.entry(&r.label).or_default().push(r);
    }
    groups
        .into_iter()
        .map(|(label, g)| {
            let train: Vec<Summary> = g.iter().map(|r| r.train).collect();
            let eval: Option<Vec<Summary>> = g.iter().map(|r| r.eval).collect();
            Row {
                label: label.to_string(),
                runs: g.len(),
                skills: g.iter().map(|r| r.n_skills as f64).sum::<f64>() / g.len() as f64,
                train: Summary::mean(&train),
                eval: eval.map(|e| Summary::mean(&e)),
            }
        })
        .collect()
}

fn header(eval: bool) -> Vec<&'static str> {
    let mut h = vec!["method", "runs", "skills", "top1", "top3", "average"];
    if eval {
        h.extend(["eval_top1", "eval_top3", "eval_average"]);
    }
    h
}

fn cells(r: &Row, precision: Option<usize>) -> Vec<String> {
    let f = |x: f64| match precision {
        Some(p) => format!("{x:.p$}"),
        None => x.to_string(),
    };
    let mut c =
        vec![r.label.clone(), r.runs.to_string(), f(r.skills), f(r.train.top1), f(r.train.top3), f(r.train.average)];
    if let Some(e) = r.eval {
        c.extend([f(e.top1), f(e.top3), f(e.average)]);
    }
    c
}

/// The table as Markdown.
pub fn markdown(rows: &[Row]) -> String {
    let eval = rows.iter().any(|r| r.eval.is_some());
    let h = header(eval);
    let mut s = format!("| {} |\n|{}\n", h.join(" | "), "---|".repeat(h.len()));
    for r in rows {
        s.push_str(&format!("| {} |\n", cells(r, Some(2)).join(" | ")));
    }
    s
}

/// The table as CSV, full precision.
pub fn csv(rows: &[Row]) -> String {
    let eval = rows.iter().any(|r| r.eval.is_some());
    let mut s = format!("{}\n", header(eval).join(","));
    for r in rows {
        s.push_str(&format!("{}\n", cells(r, None).join(",")));
    }
    s
}
