//! Skills put to use: a fine-tune trains one discovered skill on the environment's own reward.
//! Its actor starts as the source run's, the skill's one-hot fixed in its input; its critics
//! fresh or the source's; log α the source's or its own. From scratch is the same run with fresh
//! weights everywhere, the comparison every fine-tune needs. Here the skill is chosen and the
//! settings planned; `train::source` reads the source run and copies its networks in.

use std::path::Path;

use crate::algo::Agent;
use crate::backend::Backend;
use crate::config::{Critics, FineTune, Method, TrainConfig};
use crate::error::{Error, Result};
use crate::results::eval::{self, Policy};
use crate::train::source::Source;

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
    cfg.check_actor_delay(choice.actor_delay)?;
    let (source, agent) = Source::read(be, dir)?;
    source.check_settings(cfg, dir)?;
    let (skill, selection) = match choice.skill {
        Some(k) => {
            source.state.check_skill("--skill", k, dir)?;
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
        cfg.env,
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
