//! Where a fine-tune starts: its source run read and checked, and the source's networks copied
//! into the agent before the first step.

use std::path::Path;

use crate::algo::Agent;
use crate::backend::Backend;
use crate::config::{Critics, FineTune, TrainConfig};
use crate::error::{Error, Result};
use crate::run::checkpoint::{self, CheckpointState};

/// The source run of a fine-tune: its settings and its checkpoint's state, read and checked.
pub struct Source {
    /// Its `config.toml`.
    pub cfg: TrainConfig,
    /// Its checkpoint's state (skills active at the end among them).
    pub state: CheckpointState,
}

impl Source {
    /// The run in `dir`, which must hold a checkpoint of skill discovery (a folder without one
    /// is refused by the loader, in the words of [`checkpoint::Absent`]).
    pub fn read<B: Backend>(be: &B, dir: &Path) -> Result<(Self, Agent<B>)> {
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

/// Put run `p` of `agent` where fine-tune `ft` starts: the source's actor, its critics where
/// asked, its log α where asked; from scratch, the fresh weights as they are.
pub fn start_from<B: Backend>(be: &B, agent: &mut Agent<B>, p: usize, ft: &FineTune) -> Result<()> {
    if ft.from_scratch {
        return Ok(());
    }
    let (read, source) = Source::read(be, &ft.source)?;
    // The skill as the source has it now (a config.toml may name one it never trained).
    read.state.check_skill("[finetune] skill", ft.skill, &ft.source)?;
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
