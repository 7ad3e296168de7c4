//! A training session: a fresh run or a resumed one, driven until every run has its rounds,
//! its rounds and logs written, checkpoints on the way, stop signals and divergence handled.

use std::path::Path;
use std::time::Instant;

use serde_json::json;

use super::{RunIteration, Trainer};
use crate::backend::Backend;
use crate::config::{roles, TrainConfig};
use crate::error::{Error, Result};
use crate::run::progress::Progress;
use crate::run::provenance::Provenance;
use crate::run::{checkpoint, names};
use crate::run::{signals, RunDir, RunLock};

/// Train until every run has finished `cfg.episodes` rounds, writing run p's outputs into
/// `dirs[p]`. A run's checkpoint is saved when it finishes, as the run alone would save it; the
/// runs still going carry on in the same dispatches.
pub fn train<B: Backend>(cfg: &TrainConfig, be: B, dirs: &mut [RunDir]) -> Result<Trainer<B>> {
    cfg.validate()?;
    train_runs((0..cfg.runs).map(|p| cfg.for_run(p)).collect(), be, dirs)
}

/// Train runs of their own settings side by side (see [`Trainer::of_runs`]), run p's outputs
/// into `dirs[p]`, as [`train`] does.
pub fn train_runs<B: Backend>(runs: Vec<TrainConfig>, be: B, dirs: &mut [RunDir]) -> Result<Trainer<B>> {
    assert_eq!(dirs.len(), runs.len(), "one run directory per run");
    let t = Trainer::of_runs(runs, be)?;
    for (dir, run) in dirs.iter_mut().zip(&t.runs) {
        let made = Provenance::now(run.cfg.env, &t.be.name());
        made.write(&dir.path)?;
        let start = json!({ "event": "start", "device": t.be.name(), "env": run.cfg.env.name(), "envs": run.cfg.envs, "method": run.cfg.method, "runs_side_by_side": t.runs.len(), "provenance": made });
        dir.log(&start)?;
    }
    run_loop(t, dirs)
}

/// Whether the run in `dir` can go on with settings `cfg` (read from the file `from`) on this
/// build, said before anything is made: the settings its checkpoint was trained with, and the
/// engine its environment ran on.
pub fn check_resumable(cfg: &TrainConfig, dir: &Path, from: &Path) -> Result<()> {
    // Settings edited since the checkpoint was written would train another run on from this
    // one's weights; said first, since every later refusal would read them as the run's (an
    // edited --env as a build without the run's engine), after the checkpoint's own two files
    // are found to be one save's.
    checkpoint::check_pair(dir)?;
    if let Some(trained) = checkpoint::saved_config(dir) {
        let show = |was: &str, now: &str| format!("{was} in the checkpoint, {now} in the file");
        let changed = roles::fixed_changes(&trained.in_force(), &cfg.in_force(), show);
        if !changed.is_empty() {
            return Err(Error::Config(format!(
                "{} no longer holds the settings the checkpoint in {} was trained with: {}; put it back as it was written",
                from.display(),
                dir.display(),
                changed.join(", ")
            )));
        }
    }
    // Another engine is another simulation: say so before its episodes in flight fail to replay.
    Provenance::check_resume(dir, cfg.env)
}

/// Go on with the run in `dir` from its latest checkpoint, with settings `cfg` (the run's own,
/// `--episodes` perhaps raised, read from the file `from`), until it has `cfg.episodes` rounds:
/// what it writes is what the run would have written had it never stopped.
pub fn resume<B: Backend>(cfg: &TrainConfig, be: B, dir: &Path, from: &Path) -> Result<Trainer<B>> {
    // Held before its checkpoint is read, so that no other process writes it meanwhile.
    let held = RunLock::take(dir)?;
    check_resumable(cfg, dir, from)?;
    let made = Provenance::now(cfg.env, &be.name());
    let (mut t, state) = Trainer::resume(cfg, be, dir)?;
    if state.run.rounds >= cfg.episodes {
        // Rounds that ended beside the last one recorded are held back until the run goes on, so
        // metrics.csv may hold fewer than the run has finished: say so, or the count reads wrong.
        let held = t.pending[0].rounds.len();
        let recorded = match held {
            0 => String::new(),
            _ => format!(
                " ({} of them in metrics.csv; the other {held} ended beside its last and are written when it trains on)",
                state.run.rounds - held
            ),
        };
        return Err(Error::Config(format!(
            "the run in {} has finished {} rounds{recorded}; give --episodes above {} to train it further",
            dir.display(),
            state.run.rounds,
            state.run.rounds
        )));
    }
    let mut run_dir = RunDir::reopen(dir, state.files, t.env_steps, cfg, held)?;
    // The settings now in force (--episodes perhaps raised), so --config repeats this run.
    crate::run::write_atomic(&dir.join(names::CONFIG), cfg.to_toml().as_bytes())?;
    // Rounds that ended past the old --episodes, before it was raised.
    let pending = std::mem::take(&mut t.pending[0]);
    for r in &pending.rounds {
        run_dir.round(r)?;
    }
    for inc in &pending.increments {
        run_dir.increment(inc)?;
    }
    let event = json!({ "event": "resume", "device": t.be.name(), "rounds": state.run.rounds, "env_steps": t.env_steps, "episodes": cfg.episodes, "provenance": made });
    run_dir.log(&event)?;
    run_loop(t, std::slice::from_mut(&mut run_dir))
}

/// Where training has gone wrong, in words: the quantity, the step and the update, the usual
/// causes, and what is kept. The event goes to each run's log too.
fn diverged<B: Backend>(t: &Trainer<B>, what: &str, dirs: &mut [RunDir]) -> Error {
    let kept: Vec<String> = dirs
        .iter()
        .map(|d| match d.path.join(names::CHECKPOINT_WEIGHTS).exists() {
            true => format!("the last good checkpoint in {} is kept", d.path.display()),
            false => format!("{} has no checkpoint yet", d.path.display()),
        })
        .collect();
    for dir in dirs.iter_mut() {
        let event = json!({ "event": "diverged", "what": what, "env_steps": t.env_steps, "updates": t.agent.updates });
        // The error below says what matters; a log that cannot be written adds nothing to it.
        let _ = dir.log(&event).and_then(|()| dir.flush());
    }
    // A start state drawn too far from the model's own cannot be simulated.
    let noise = t.cfg.reset_noise.map(|noise| {
        format!(
            "the start state's noise (--reset-noise {}) is more than the simulation can hold",
            crate::bounds::shown(noise)
        )
    });
    let causes = if what.starts_with(super::AT_RESET) {
        noise.unwrap_or_else(|| "the environment's start state is not finite".to_string())
    } else if what.starts_with(super::UNSTABLE) {
        noise.unwrap_or_else(|| {
            "the environment's own start noise and actions within their bounds should never do this: please report it \
             with the run's config.toml"
                .to_string()
        })
    } else {
        "the usual causes are a learning rate too high (--lr), --auto-alpha with a high --lr, or many --updates-per-step"
            .to_string()
    };
    Error::Diverged(format!(
        "{what} at environment step {}, update {}; {causes}; {}",
        t.env_steps,
        t.agent.updates,
        kept.join(", ")
    ))
}

/// A divergence with its place and causes; any other error as it is.
fn explained<B: Backend>(t: &Trainer<B>, e: Error, dirs: &mut [RunDir]) -> Error {
    match e {
        Error::Diverged(what) => diverged(t, &what, dirs),
        e => e,
    }
}

/// The training loop of [`train`] and [`resume`].
fn run_loop<B: Backend>(mut t: Trainer<B>, dirs: &mut [RunDir]) -> Result<Trainer<B>> {
    let cfg = t.cfg.clone();
    let mut progress = Progress::new(cfg.episodes * cfg.runs, cfg.runs);
    let place = match &*dirs {
        [one] => format!("run directory {}", one.path.display()),
        [first, .., last] => {
            format!(
                "{} runs side by side, run directories {} … {}",
                cfg.runs,
                first.path.display(),
                last.path.display()
            )
        }
        [] => unreachable!("--runs is at least 1"),
    };
    progress.println(&format!("training on {} with {} copies; {place}", t.be.name(), cfg.envs));
    // Runs side by side are told apart by their folders' names (seed-S, or a grid run's).
    let label = |dir: &RunDir| match dir.path.file_name() {
        Some(name) if cfg.runs > 1 => format!("{}: ", name.to_string_lossy()),
        _ => String::new(),
    };
    let labels: Vec<String> = dirs.iter().map(label).collect();
    let start = Instant::now();
    let (mut last_log_steps, mut last_log_time, mut last_flush) = (t.env_steps, Instant::now(), Instant::now());
    let mut recent: Vec<Vec<f64>> = vec![Vec::new(); cfg.runs];
    let mut finished = vec![false; cfg.runs];
    while finished.contains(&false) {
        // A stop signal is taken between iterations, when every file is as the last one left it.
        if let Some(signal) = signals::requested() {
            return Err(stop(&mut t, dirs, &finished, signal));
        }
        let rounds_before: Vec<usize> = t.runs.iter().map(|r| r.rounds).collect();
        let it = match t.iterate() {
            Ok(it) => it,
            Err(e) => return Err(explained(&t, e, dirs)),
        };
        for (p, (dir, done)) in dirs.iter_mut().zip(&it.runs).enumerate().filter(|(p, _)| !finished[*p]) {
            for r in done.rounds.iter().filter(|r| r.episode <= cfg.episodes) {
                dir.round(r)?;
                recent[p].push(r.env_return);
            }
            for inc in done.increments.iter().filter(|inc| inc.episode <= cfg.episodes) {
                dir.increment(inc)?;
                progress.println(&format!("{}round {}: skills {} -> {}", labels[p], inc.episode, inc.from, inc.to));
            }
            // What ended past --episodes waits in the final checkpoint, for a run trained further.
            t.pending[p] = RunIteration {
                rounds: done.rounds.iter().filter(|r| r.episode > cfg.episodes).cloned().collect(),
                increments: done.increments.iter().filter(|inc| inc.episode > cfg.episodes).copied().collect(),
            };
        }
        let due = t.env_steps - last_log_steps >= cfg.log_every as u64;
        let ending: Vec<bool> = (0..cfg.runs).map(|p| !finished[p] && t.runs[p].rounds >= cfg.episodes).collect();
        // A checkpoint on the way for each run that passed a multiple of --checkpoint-every.
        for p in (0..cfg.runs).filter(|&p| !finished[p] && !ending[p] && cfg.checkpoint_every > 0) {
            let every = cfg.checkpoint_every;
            if t.runs[p].rounds / every > rounds_before[p] / every {
                let event = json!({ "event": "checkpoint", "rounds": t.runs[p].rounds, "env_steps": t.env_steps });
                if let Err(e) = t.save_checkpoint(p, &mut dirs[p], &event) {
                    return Err(explained(&t, e, dirs));
                }
            }
        }
        if last_flush.elapsed().as_secs_f64() >= 2.0 {
            for dir in dirs.iter_mut() {
                dir.flush()?;
            }
            last_flush = Instant::now();
        }
        if !(due || ending.contains(&true)) {
            continue;
        }
        let sps = (t.env_steps - last_log_steps) as f64 / last_log_time.elapsed().as_secs_f64().max(1e-9);
        let stats = t.read_stats();
        let not_finite = stats
            .iter()
            .flat_map(|s| s.each())
            .find_map(|(_, name, values)| values.iter().find(|x| !x.is_finite()).map(|x| format!("{name} is {x}")));
        if let Some(what) = not_finite {
            return Err(diverged(&t, &what, dirs));
        }
        let mean = |v: &[f64]| (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64);
        let all_recent: Vec<f64> = recent.iter().flatten().copied().collect();
        for p in (0..cfg.runs).filter(|&p| !finished[p] && (due || ending[p])) {
            let mut line = t.log_line(p, stats.as_ref(), sps, mean(&recent[p]));
            line["time_s"] = json!(start.elapsed().as_secs_f64());
            dirs[p].log(&line)?;
            dirs[p].flush()?;
            recent[p].clear();
        }
        for p in (0..cfg.runs).filter(|&p| ending[p]) {
            let time_s = start.elapsed().as_secs_f64();
            let end = json!({ "event": "end", "rounds": cfg.episodes, "env_steps": t.env_steps, "time_s": time_s });
            if let Err(e) = t.save_checkpoint(p, &mut dirs[p], &end) {
                return Err(explained(&t, e, dirs));
            }
            finished[p] = true;
        }
        let n: Vec<String> = t.runs.iter().map(|r| r.schedule.n().to_string()).collect();
        let returns = match mean(&all_recent) {
            Some(r) => format!("mean return {r:.2}"),
            None => "no episode ended since the last report".into(),
        };
        let status = format!("n={} steps={} sps={:.0} {returns}", n.join(","), t.env_steps, sps * cfg.runs as f64);
        progress.update(t.runs.iter().map(|r| r.rounds.min(cfg.episodes)).sum(), &status);
        if due {
            (last_log_steps, last_log_time) = (t.env_steps, Instant::now());
        }
    }
    progress.finish();
    Ok(t)
}

/// A stop signal arrived: checkpoint every run still going, and say how to go on.
fn stop<B: Backend>(t: &mut Trainer<B>, dirs: &mut [RunDir], finished: &[bool], signal: i32) -> Error {
    let name = signals::name(signal);
    let mut going = Vec::new();
    for (p, dir) in dirs.iter_mut().enumerate().filter(|(p, _)| !finished[*p]) {
        let event = json!({ "event": "stopped", "signal": name, "rounds": t.runs[p].rounds, "env_steps": t.env_steps });
        if let Err(e) = t.save_checkpoint(p, dir, &event) {
            return e;
        }
        going.push(dir.path.display().to_string());
    }
    let resume: Vec<String> = going.iter().map(|d| format!("iterdiayn-gpu train --resume {d}")).collect();
    Error::Stopped {
        signal,
        message: format!(
            "stopped by {name} after {} environment steps; the checkpoint holds everything, continue with: {}",
            t.env_steps,
            resume.join(" ; ")
        ),
    }
}
