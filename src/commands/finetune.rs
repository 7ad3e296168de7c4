//! `iterdiayn-gpu finetune RUN --skill K|best`: the source run read and checked, the skill
//! chosen (by a short evaluation for `best`), then a run like any other, trained on the task's
//! reward from the source's weights (or from fresh ones with `--from-scratch`).

use crate::backend::CpuBackend;
use crate::cli::FinetuneArgs;
use crate::error::Result;

/// `iterdiayn-gpu finetune`.
pub fn finetune(args: &FinetuneArgs) -> Result<()> {
    // The source is read on the CPU: its weights are copied into the run's agent at its start.
    let cfg = crate::finetune::plan(&CpuBackend::<f32>::new(), &args.run, &args.cfg, &args.choice()?)?;
    let ft = cfg.finetune.as_ref().expect("a fine-tune's settings");
    let mode = if ft.from_scratch { "from scratch" } else { "fine-tuning" };
    eprintln!("{mode} skill {} of {} on the environment's reward", ft.skill, args.run.display());
    super::train::start(&cfg)
}
