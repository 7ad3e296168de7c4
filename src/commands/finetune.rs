//! `iterdiayn-gpu finetune RUN --skill K|best`: the source run read and checked, the skill
//! chosen (by a short evaluation for `best`), then a run like any other, trained on the task's
//! reward from the source's weights (or from fresh ones with `--from-scratch`).

use crate::backend::CpuBackend;
use crate::cli::{FinetuneArgs, SkillChoice};
use crate::config::{FineTune, Method};
use crate::error::{Error, Result};
use crate::finetune::{select, Source};

/// `iterdiayn-gpu finetune`.
pub fn finetune(args: &FinetuneArgs) -> Result<()> {
    crate::bounds::check("--select-episodes", args.select_episodes as u64)?;
    let mut cfg = args.cfg.clone();
    // The source is read on the CPU: its weights are copied into the run's agent at its start.
    let be = CpuBackend::<f32>::new();
    let (source, agent) = Source::read(&be, &args.run)?;
    source.check_settings(&cfg, &args.run)?;
    let (skill, selection) = match args.skill {
        SkillChoice::Skill(k) => {
            source.check_skill(k, &args.run)?;
            (k, Vec::new())
        }
        SkillChoice::Best => {
            let episodes = args.select_episodes;
            eprintln!("choosing the skill: {} active skills, {episodes} episodes each", source.active());
            let (best, scores) = select(&be, &source, &agent, episodes, cfg.seed)?;
            for (k, score) in scores.iter().enumerate() {
                eprintln!("  skill {k}: mean return {score:.2}{}", if k == best { "  (best)" } else { "" });
            }
            (best, scores)
        }
    };
    let source_dir = std::fs::canonicalize(&args.run).map_err(Error::io("find", &args.run))?;
    // One skill plays every episode: a fixed set of the source's skills, none added.
    cfg.method = Method::Baseline;
    cfg.skills = source.active();
    cfg.finetune = Some(FineTune {
        source: source_dir,
        source_method: source.cfg.method,
        skill,
        critics: args.critics,
        source_alpha: !args.from_scratch && !args.given.iter().any(|g| g == "alpha"),
        from_scratch: args.from_scratch,
        select_episodes: if args.skill == SkillChoice::Best { args.select_episodes } else { 0 },
        selection,
    });
    let mode = if args.from_scratch { "from scratch" } else { "fine-tuning" };
    eprintln!("{mode} skill {skill} of {} on the environment's reward", args.run.display());
    super::train::start(&cfg)
}
