//! Checkpoints: weights and optimiser moments as safetensors (`checkpoint.safetensors`, loadable
//! in PyTorch with `safetensors.torch.load_file`), everything else as JSON (`checkpoint.json`).
//!
//! Tensor names are `<net>.<i>` for the i-th parameter of `actor`, `critic`, `critic_target` and
//! `disc` (weights `[1, in, out]`, biases `[1, 1, out]`, alternating; `[2, ·, ·]` for the twin
//! critics), `<net>.adam_m.<i>` and `<net>.adam_v.<i>` for Adam's moments, and `log_alpha`
//! (`[1, 1, 1]`). A checkpoint holds one run, also of runs trained side by side.

use std::path::Path;

use safetensors::tensor::{Dtype, SafeTensors, TensorView};
use serde::{Deserialize, Serialize};

use super::write_atomic;
use crate::algo::{Agent, AgentConfig};
use crate::backend::Backend;
use crate::config::TrainConfig;
use crate::error::{Error, Result};

/// The checkpoint format this build writes and reads.
pub const FORMAT: u32 = 1;

/// The JSON half of a checkpoint.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct CheckpointState {
    /// [`FORMAT`].
    pub format: u32,
    /// The run's settings.
    pub config: TrainConfig,
    /// The agent's sizes and hyperparameters.
    pub agent: AgentConfig,
    /// Active skills when it was written.
    pub n_skills: usize,
    /// Rounds completed.
    pub rounds: usize,
    /// Environment steps over all copies.
    pub env_steps: u64,
    /// Gradient updates.
    pub updates: u64,
    /// Adam steps of actor, critic, discriminator and α.
    pub adam_steps: [u64; 4],
}

/// Visit every tensor of an agent with its checkpoint name, in one fixed order; one list makes
/// both the shared and the mutable visitor.
macro_rules! visit_tensors {
    ($name:ident, $iter:ident, $($mut:ident)?) => {
        fn $name<B: Backend>(agent: &$($mut)? Agent<B>, mut f: impl FnMut(String, &$($mut)? B::Tensor) -> Result<()>) -> Result<()> {
            let Agent { actor, critic, critic_target, disc, actor_opt, critic_opt, disc_opt, log_alpha, .. } = agent;
            for (name, net, opt) in [
                ("actor", actor, Some(actor_opt)),
                ("critic", critic, Some(critic_opt)),
                ("critic_target", critic_target, None),
                ("disc", disc, Some(disc_opt)),
            ] {
                for (i, p) in net.params.$iter().enumerate() {
                    f(format!("{name}.{i}"), p)?;
                }
                if let Some(opt) = opt {
                    for (i, (m, v)) in opt.m.$iter().zip(opt.v.$iter()).enumerate() {
                        f(format!("{name}.adam_m.{i}"), m)?;
                        f(format!("{name}.adam_v.{i}"), v)?;
                    }
                }
            }
            f("log_alpha".into(), log_alpha)
        }
    };
}
visit_tensors!(visit, iter,);
visit_tensors!(visit_mut, iter_mut, mut);

/// Write run p of the agent's runs into `dir` as `checkpoint.safetensors` and
/// `checkpoint.json`, each atomically: a one-run checkpoint, as that run alone would write it
/// (`state` describes that run).
pub fn save<B: Backend>(be: &B, agent: &Agent<B>, p: usize, state: &CheckpointState, dir: &Path) -> Result<()> {
    let runs = agent.cfg.runs;
    assert!(p < runs && state.agent.runs == 1, "a checkpoint holds one of the agent's runs");
    let mut named: Vec<(String, Vec<usize>, Vec<u8>)> = Vec::new();
    visit(agent, |name, t| {
        let [copies, rows, cols] = be.shape(t);
        let data = be.download(t);
        // Copy c of run p (twin critics have two) sits at run index c·P + p.
        let per_run = rows * cols;
        let bytes = (0..copies / runs)
            .flat_map(|c| &data[(c * runs + p) * per_run..(c * runs + p + 1) * per_run])
            .flat_map(|x| x.to_le_bytes())
            .collect();
        named.push((name, vec![copies / runs, rows, cols], bytes));
        Ok(())
    })?;
    let views = named
        .iter()
        .map(|(n, s, b)| {
            Ok((n.as_str(), TensorView::new(Dtype::F32, s.clone(), b).map_err(|e| Error::Checkpoint(e.to_string()))?))
        })
        .collect::<Result<Vec<_>>>()?;
    let bytes = safetensors::serialize(views, &None)
        .map_err(|e| Error::Checkpoint(format!("could not encode the checkpoint: {e}")))?;
    write_atomic(&dir.join("checkpoint.safetensors"), &bytes)?;
    let json = serde_json::to_vec_pretty(state).expect("checkpoint state serialises");
    write_atomic(&dir.join("checkpoint.json"), &json)
}

/// Read the checkpoint in `dir` back into a fresh agent on `be`.
pub fn load<B: Backend>(be: &B, dir: &Path) -> Result<(Agent<B>, CheckpointState)> {
    let json_path = dir.join("checkpoint.json");
    let weights_path = dir.join("checkpoint.safetensors");
    let bad =
        |what: &Path, why: String| Error::Checkpoint(format!("{} is not a usable checkpoint: {why}", what.display()));
    let text = std::fs::read(&json_path).map_err(|e| bad(&json_path, e.to_string()))?;
    let state: CheckpointState = serde_json::from_slice(&text).map_err(|e| bad(&json_path, e.to_string()))?;
    if state.format != FORMAT {
        return Err(bad(&json_path, format!("format {} (this build reads format {FORMAT})", state.format)));
    }
    let bytes = std::fs::read(&weights_path).map_err(|e| bad(&weights_path, e.to_string()))?;
    let tensors = SafeTensors::deserialize(&bytes).map_err(|e| bad(&weights_path, e.to_string()))?;
    let mut agent = Agent::new(be, state.agent.clone());
    let fill = |name: String, t: &mut B::Tensor| -> Result<()> {
        let view = tensors.tensor(&name).map_err(|_| bad(&weights_path, format!("tensor {name} is missing")))?;
        let want = be.shape(t);
        if view.dtype() != Dtype::F32 || view.shape() != want {
            return Err(bad(
                &weights_path,
                format!("tensor {name} is {:?} {:?}, expected F32 {want:?}", view.dtype(), view.shape()),
            ));
        }
        let data: Vec<f32> =
            view.data().chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect();
        be.overwrite(t, &data);
        Ok(())
    };
    visit_mut(&mut agent, fill)?;
    agent.actor_opt.t = state.adam_steps[0];
    agent.critic_opt.t = state.adam_steps[1];
    agent.disc_opt.t = state.adam_steps[2];
    agent.alpha_opt.t = state.adam_steps[3];
    agent.updates = state.updates;
    Ok((agent, state))
}
