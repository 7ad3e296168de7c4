//! Skills put to use: a fine-tune trains one discovered skill on the environment's own reward.
//! Its actor starts as the source run's, the skill's one-hot fixed in its input; its critics
//! fresh or the source's; log α the source's or its own. From scratch is the same run with fresh
//! weights everywhere, the comparison every fine-tune needs.

use std::path::Path;

use crate::algo::Agent;
use crate::backend::Backend;
use crate::config::{Critics, FineTune, Method, TrainConfig};
use crate::error::{Error, Result};
use crate::results::eval::{self, Policy};
use crate::run::checkpoint::{self, CheckpointState};
use crate::run::names;

/// The source run of a fine-tune: its settings and its checkpoint's state, read and checked.
pub struct Source {
    /// Its `config.toml`.
    pub cfg: TrainConfig,
    /// Its checkpoint's state (skills active at the end among them).
    pub state: CheckpointState,
}

impl Source {
    /// The run in `dir`, which must hold a checkpoint of skill discovery.
    pub fn read<B: Backend>(be: &B, dir: &Path) -> Result<(Self, Agent<B>)> {
        if !dir.join(names::CHECKPOINT_WEIGHTS).exists() {
            return Err(Error::Config(format!(
                "{} holds no checkpoint to fine-tune from (checkpoint.safetensors is missing)",
                dir.display()
            )));
        }
        let (agent, state) = checkpoint::load(be, dir)?;
        if state.config.finetune.is_some() {
            return Err(Error::Config(format!(
                "{} is itself a fine-tune; fine-tune the skill discovery run it came from",
                dir.display()
            )));
        }
        Ok((Self { cfg: state.config.clone(), state }, agent))
    }

    /// Skills active when the source's checkpoint was written.
    pub fn active(&self) -> usize {
        self.state.n_skills
    }

    /// Refuse a skill that was not active at the end of the source run.
    pub fn check_skill(&self, skill: usize, dir: &Path) -> Result<()> {
        if skill >= self.active() {
            return Err(Error::Config(format!(
                "skill {skill} is not active in {}: it ended with {} skills (0 to {})",
                dir.display(),
                self.active(),
                self.active() - 1
            )));
        }
        Ok(())
    }

    /// Refuse settings `cfg` cannot fine-tune the source with: another environment, or networks
    /// of other shapes.
    pub fn check_settings(&self, cfg: &TrainConfig, dir: &Path) -> Result<()> {
        let src = &self.cfg;
        if cfg.env != src.env {
            return Err(Error::Config(format!(
                "{} was trained on {}; a fine-tune trains on its source run's environment, not {}",
                dir.display(),
                src.env,
                cfg.env
            )));
        }
        let kept = [
            ("--hidden", cfg.hidden != src.hidden),
            ("--max-skills", cfg.max_skills != src.max_skills),
            ("--learner", cfg.learner() != src.learner()),
        ];
        if let Some((flag, _)) = kept.iter().find(|(_, changed)| *changed) {
            return Err(Error::Config(format!(
                "a fine-tune keeps the networks of {}: {flag} cannot change",
                dir.display()
            )));
        }
        Ok(())
    }
}

/// Which skill to fine-tune and how: what `finetune` and `grid --finetune` are told.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Choice {
    /// A skill, or None for the best of a short evaluation.
    pub skill: Option<usize>,
    /// Episodes each active skill plays to choose the best.
    pub select_episodes: usize,
    /// Where the critics start.
    pub critics: Critics,
    /// Fresh weights everywhere.
    pub from_scratch: bool,
    /// Whether `--alpha` was given (else log α is the source's).
    pub alpha_given: bool,
    /// Updates in which only the critics learn.
    pub actor_delay: u64,
}

/// The settings of a fine-tune of the run in `dir` as `choice` says, its other settings the
/// source's under `cfg`'s (the settings given on the command line, already over the source's):
/// the skill chosen (played first for `best`, each score printed), one skill in every episode.
pub fn plan<B: Backend>(be: &B, dir: &Path, cfg: &TrainConfig, choice: &Choice) -> Result<TrainConfig> {
    crate::bounds::check("--select-episodes", choice.select_episodes as u64)?;
    crate::bounds::check("--actor-delay", choice.actor_delay)?;
    // Every flag is checked before the selection's episodes are played.
    cfg.validate()?;
    let (source, agent) = Source::read(be, dir)?;
    source.check_settings(cfg, dir)?;
    let (skill, selection) = match choice.skill {
        Some(k) => {
            source.check_skill(k, dir)?;
            (k, Vec::new())
        }
        None => {
            let episodes = choice.select_episodes;
            eprintln!(
                "{}: choosing the skill, {} active skills, {episodes} episodes each",
                dir.display(),
                source.active()
            );
            let (best, scores) = select(be, &source, &agent, episodes, cfg.seed)?;
            for (k, score) in scores.iter().enumerate() {
                eprintln!("  skill {k}: mean return {score:.2}{}", if k == best { "  (best)" } else { "" });
            }
            (best, scores)
        }
    };
    let source_dir = std::fs::canonicalize(dir).map_err(Error::io("find", dir))?;
    Ok(TrainConfig {
        // One skill plays every episode: a fixed set of the source's skills, none added.
        method: Method::Baseline,
        skills: source.active(),
        finetune: Some(FineTune {
            source: source_dir,
            source_method: source.cfg.method,
            skill,
            critics: choice.critics,
            source_alpha: !choice.from_scratch && !choice.alpha_given,
            from_scratch: choice.from_scratch,
            select_episodes: if choice.skill.is_none() { choice.select_episodes } else { 0 },
            actor_delay: choice.actor_delay,
            selection,
        }),
        ..cfg.clone()
    })
}

/// Each active skill's mean return over `episodes` fresh episodes of mean actions on the
/// environment's reward (seeded by `seed`), and the skill with the best (the first on a tie).
pub fn select<B: Backend>(
    be: &B,
    source: &Source,
    agent: &Agent<B>,
    episodes: usize,
    seed: u64,
) -> Result<(usize, Vec<f64>)> {
    let cfg = &source.cfg;
    let skills = cfg.skill_count(source.active());
    let evals = eval::evaluate(
        be,
        agent,
        &cfg.env,
        cfg.env_options(),
        cfg.episode_limit(),
        skills,
        episodes,
        Policy::Mean,
        seed,
    )?;
    let scores: Vec<f64> = evals.iter().map(eval::SkillEval::mean_return).collect();
    let best = (0..scores.len()).fold(0, |best, k| if scores[k] > scores[best] { k } else { best });
    Ok((best, scores))
}

/// Put run `p` of `agent` where fine-tune `ft` starts: the source's actor, its critics where
/// asked, its log α where asked; from scratch, the fresh weights as they are.
pub fn start_from<B: Backend>(be: &B, agent: &mut Agent<B>, p: usize, ft: &FineTune) -> Result<()> {
    if ft.from_scratch {
        return Ok(());
    }
    let (_, source) = Source::read(be, &ft.source)?;
    let runs = agent.cfg.runs;
    let mut pairs: Vec<(&B::Tensor, &mut B::Tensor)> = Vec::new();
    pairs.extend(source.actor.params.iter().zip(agent.actor.params.iter_mut()));
    if ft.critics == Critics::Pretrained {
        pairs.extend(source.critic.params.iter().zip(agent.critic.params.iter_mut()));
        if let (Some(from), Some(to)) = (&source.critic_target, &mut agent.critic_target) {
            pairs.extend(from.params.iter().zip(to.params.iter_mut()));
        }
        if let (Some(from), Some(to)) = (&source.value, &mut agent.value) {
            pairs.extend(from.net.params.iter().zip(to.net.params.iter_mut()));
            pairs.extend(from.target.params.iter().zip(to.target.params.iter_mut()));
        }
    }
    if ft.source_alpha {
        pairs.push((&source.log_alpha, &mut agent.log_alpha));
    }
    for (from, to) in pairs {
        let ([copies, rows, cols], want) = (be.shape(from), be.shape(to));
        if want != [copies * runs, rows, cols] {
            return Err(Error::Config(format!(
                "the networks of {} ({rows} × {cols}) do not fit this run's ({} × {})",
                ft.source.display(),
                want[1],
                want[2]
            )));
        }
        // Copy c of run p (twin critics have two) sits at run index c·P + p.
        let (src, mut dst) = (be.download(from), be.download(to));
        let per = rows * cols;
        for c in 0..copies {
            dst[(c * runs + p) * per..(c * runs + p + 1) * per].copy_from_slice(&src[c * per..(c + 1) * per]);
        }
        be.overwrite(to, &dst);
    }
    Ok(())
}
