//! Checkpoints: weights and optimiser moments as safetensors (`checkpoint.safetensors`, loadable
//! in PyTorch with `safetensors.torch.load_file`), everything else as JSON, both in that file's
//! metadata (under `state`, so one rename moves weights and state together) and, for people and
//! tools, in `checkpoint.json`.
//!
//! Tensor names say what they are: `<net>.layers.<l>.weight` (`[1, in, out]`: y = x · W + b, the
//! transpose of PyTorch's `nn.Linear.weight`) and `<net>.layers.<l>.bias` (`[1, 1, out]`) for
//! layer l of `actor`, `critic`, `critic_target` (SAC v2), `disc`, and `value` and `value_target`
//! (SAC v1) (`[2, ·, ·]` for the twin critics),
//! each with Adam's moments `….adam_m` and `….adam_v`; `log_alpha` (`[1, 1, 1]`) with its
//! moments; and the extra tensors the trainer adds (`envs.actions`, see [`super::resume`]). The
//! layout ([`LAYOUT`]) is in the state, in the file's metadata. A checkpoint holds one run, also
//! of runs trained side by side. Formats 1 and 2 named the i-th parameter `<net>.<i>`.

use std::collections::{BTreeMap, HashMap};
use std::path::Path;

use safetensors::tensor::{Dtype, SafeTensors, TensorView};
use serde::{Deserialize, Serialize};

use super::names;
use super::resume::ResumeState;
use super::write_atomic;
use crate::algo::sac_diayn::StateValue;
use crate::algo::{Agent, AgentConfig};
use crate::backend::Backend;
use crate::config::TrainConfig;
use crate::error::{Error, Result};
use crate::files;

/// The checkpoint format this build writes. It also reads format 2 (parameters named by their
/// index) and format 1 (besides, no resume state and no moments of log α) for evaluation.
pub const FORMAT: u32 = 3;

/// How to use the networks of a checkpoint, in its state (`layout`) for a reader in any
/// language.
pub const LAYOUT: &str = "Every network is an MLP: layers.0 and layers.1 with ReLU after them, layers.2 linear. A layer computes y = x @ weight[p] + bias[p], weight [runs, in, out] (the transpose of torch.nn.Linear.weight), bias [runs, 1, out]; runs is 1 (2 for the twin critics, critic 1 then 2). actor input: observation then one-hot skill (max_skills wide); actor output: mean (act_dim) then log std (act_dim, clamped to [-20, 2]); action = tanh(mean + exp(log std) * noise), the mean action tanh(mean), in [-1, 1], scaled to the environment's bounds as low + (a + 1) / 2 * (high - low). critic input: observation, one-hot skill, action in [-1, 1]; output Q. value (the sac-v1 learner's state value V; value_target its Polyak-averaged copy) input: observation, one-hot skill; output V. disc input: observation; output logits over max_skills skills. alpha = exp(log_alpha).";

/// A tensor's name in checkpoints of `format`: parameter `i` of `net` (weights and biases
/// alternating), or one of its Adam moments (`moment` = `adam_m`, `adam_v`).
fn tensor_name(format: u32, net: &str, i: usize, moment: Option<&str>) -> String {
    match (format, moment) {
        (1 | 2, None) => format!("{net}.{i}"),
        (1 | 2, Some(m)) => format!("{net}.{m}.{i}"),
        (_, None) => format!("{net}.layers.{}.{}", i / 2, ["weight", "bias"][i % 2]),
        (_, Some(m)) => format!("{net}.layers.{}.{}.{m}", i / 2, ["weight", "bias"][i % 2]),
    }
}

/// The name of log α's moment `moment` in checkpoints of `format`.
fn alpha_moment_name(format: u32, moment: &str) -> String {
    match format {
        1 | 2 => format!("log_alpha.{moment}.0"),
        _ => format!("log_alpha.{moment}"),
    }
}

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
    /// What `train --resume` needs besides the tensors (absent in format 1).
    #[serde(default)]
    pub resume: Option<ResumeState>,
    /// How to use the networks ([`LAYOUT`]; absent before format 3).
    #[serde(default)]
    pub layout: String,
    /// Each tensor's checksum (FNV-1a, 64 bits, of its little-endian bytes, in hex), filled in by
    /// [`save`]: a tensor whose bytes changed on disk is refused by name. Under `replay.bin`, the
    /// [`ReplaySum`](super::resume::ReplaySum) of the transitions the checkpoint needs from that
    /// file. Absent in checkpoints written before them, which load unchecked.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub checksums: BTreeMap<String, String>,
}

impl CheckpointState {
    /// Refuses skill `skill` where the run whose checkpoint this is (in `dir`) did not have it
    /// when the checkpoint was written; `what` names where the skill was given (`--skill`, or a
    /// fine-tune's `[finetune] skill` setting).
    pub fn check_skill(&self, what: &str, skill: usize, dir: &Path) -> Result<()> {
        if skill < self.n_skills {
            return Ok(());
        }
        Err(Error::Config(format!(
            "{what} {skill} is not a skill of the run in {}, which ended with {} (0 to {})",
            dir.display(),
            self.n_skills,
            self.n_skills.saturating_sub(1)
        )))
    }
}

/// FNV-1a (64 bits) of `bytes`, in hex: a tensor's checksum.
fn checksum(bytes: &[u8]) -> String {
    let hash = bytes.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, &b| (h ^ b as u64).wrapping_mul(0x0100_0000_01b3));
    format!("{hash:016x}")
}

/// A tensor saved beside the agent's: name, shape and values.
pub struct Extra<'a> {
    /// The tensor's name.
    pub name: &'a str,
    /// Its shape.
    pub shape: Vec<usize>,
    /// Its values, row-major.
    pub data: &'a [f32],
}

/// A checkpoint read back.
pub struct Loaded<B: Backend> {
    /// The networks, moments and counters.
    pub agent: Agent<B>,
    /// The state.
    pub state: CheckpointState,
    /// The extra tensors asked for, by name: shape and values.
    pub extras: HashMap<String, (Vec<usize>, Vec<f32>)>,
}

/// Visit every tensor of an agent with its name in checkpoints of `format`, in one fixed order;
/// one list makes both the shared and the mutable visitor.
macro_rules! visit_tensors {
    ($name:ident, $iter:ident, $($mut:ident)?) => {
        fn $name<B: Backend>(agent: &$($mut)? Agent<B>, format: u32, mut f: impl FnMut(String, &$($mut)? B::Tensor) -> Result<()>) -> Result<()> {
            let Agent { actor, critic, critic_target, value, disc, actor_opt, critic_opt, disc_opt, log_alpha, alpha_opt, .. } = agent;
            let mut nets = vec![("actor", actor, Some(actor_opt)), ("critic", critic, Some(critic_opt))];
            if let Some(target) = critic_target {
                nets.push(("critic_target", target, None));
            }
            nets.push(("disc", disc, Some(disc_opt)));
            if let Some(StateValue { net, target, opt }) = value {
                nets.push(("value", net, Some(opt)));
                nets.push(("value_target", target, None));
            }
            for (name, net, opt) in nets {
                for (i, p) in net.params.$iter().enumerate() {
                    f(tensor_name(format, name, i, None), p)?;
                }
                if let Some(opt) = opt {
                    for (i, (m, v)) in opt.m.$iter().zip(opt.v.$iter()).enumerate() {
                        f(tensor_name(format, name, i, Some("adam_m")), m)?;
                        f(tensor_name(format, name, i, Some("adam_v")), v)?;
                    }
                }
            }
            f("log_alpha".into(), log_alpha)?;
            for (m, v) in alpha_opt.m.$iter().zip(alpha_opt.v.$iter()) {
                f(alpha_moment_name(format, "adam_m"), m)?;
                f(alpha_moment_name(format, "adam_v"), v)?;
            }
            Ok(())
        }
    };
}
visit_tensors!(visit, iter,);
visit_tensors!(visit_mut, iter_mut, mut);

/// Write run p of the agent's runs into `dir` as `checkpoint.safetensors` (with `extras`) and
/// `checkpoint.json`, each atomically: a one-run checkpoint, as that run alone would write it
/// (`state` describes that run). Nothing is written when a tensor holds a value that is not
/// finite: the error names it, and the last checkpoint stays as it was.
pub fn save<B: Backend>(
    be: &B,
    agent: &Agent<B>,
    p: usize,
    state: &CheckpointState,
    extras: &[Extra<'_>],
    dir: &Path,
) -> Result<()> {
    let runs = agent.cfg.runs;
    assert!(p < runs && state.agent.runs == 1, "a checkpoint holds one of the agent's runs");
    let mut named: Vec<(String, Vec<usize>, Vec<u8>)> = Vec::new();
    visit(agent, FORMAT, |name, t| {
        let [copies, rows, cols] = be.shape(t);
        let data = be.download(t);
        // Copy c of run p (twin critics have two) sits at run index c·P + p.
        let per_run = rows * cols;
        let values: Vec<f32> = (0..copies / runs)
            .flat_map(|c| &data[(c * runs + p) * per_run..(c * runs + p + 1) * per_run])
            .copied()
            .collect();
        if let Some(bad) = values.iter().find(|x| !x.is_finite()) {
            return Err(Error::Diverged(format!("the tensor {name} of the checkpoint holds {bad}")));
        }
        named.push((name, vec![copies / runs, rows, cols], values.iter().flat_map(|x| x.to_le_bytes()).collect()));
        Ok(())
    })?;
    for e in extras {
        named.push((e.name.to_string(), e.shape.clone(), e.data.iter().flat_map(|x| x.to_le_bytes()).collect()));
    }
    let views = named
        .iter()
        .map(|(n, s, b)| {
            Ok((n.as_str(), TensorView::new(Dtype::F32, s.clone(), b).map_err(|e| Error::Checkpoint(e.to_string()))?))
        })
        .collect::<Result<Vec<_>>>()?;
    let mut state = state.clone();
    state.checksums.extend(named.iter().map(|(n, _, b)| (n.clone(), checksum(b))));
    let state = &state;
    let json = serde_json::to_string(state).expect("checkpoint state serialises");
    // One entry: safetensors writes a map's entries in no fixed order.
    let metadata = HashMap::from([("state".to_string(), json)]);
    let bytes = safetensors::serialize(views, &Some(metadata))
        .map_err(|e| Error::Checkpoint(format!("could not encode the checkpoint: {e}")))?;
    // The JSON is written in full before the weights move into place and renamed after them. A
    // run stopped between the two renames leaves new weights beside the old JSON, with the new
    // JSON waiting in `checkpoint.json.tmp`; `load_with` accepts that pair.
    let json = serde_json::to_vec_pretty(state).expect("checkpoint state serialises");
    let (json_path, pending) = (dir.join(names::CHECKPOINT_STATE), dir.join(PENDING_JSON));
    files::write(&pending, &json).map_err(Error::io("write", &pending))?;
    write_atomic(&dir.join(names::CHECKPOINT_WEIGHTS), &bytes)?;
    std::fs::rename(&pending, &json_path).map_err(Error::io("rename into place", &json_path))
}

/// Where [`save`] writes `checkpoint.json` before the weights move into place.
const PENDING_JSON: &str = "checkpoint.json.tmp";

/// The rounds the checkpoint in `dir` holds, as [`load`] would read them, without reading its
/// weights. None where there is no checkpoint or neither of its records reads.
pub fn saved_rounds(dir: &Path) -> Option<usize> {
    saved_state(dir)?["rounds"].as_u64().map(|r| r as usize)
}

/// The settings the checkpoint in `dir` was trained with, as [`load`] would read them, without
/// reading its weights. None where there is no checkpoint or its record does not read.
pub fn saved_config(dir: &Path) -> Option<TrainConfig> {
    serde_json::from_value(saved_state(dir)?.get("config")?.clone()).ok()
}

/// The checkpoint's state in `dir`: the one recorded in the weights file's header, which is the
/// one that counts (a save stopped between its two renames leaves an older `checkpoint.json`
/// beside it), else `checkpoint.json`'s.
fn saved_state(dir: &Path) -> Option<serde_json::Value> {
    recorded_state(dir).or_else(|| read_json(&dir.join(names::CHECKPOINT_STATE)))
}

/// The state recorded in the header of the weights file in `dir`, where it reads.
fn recorded_state(dir: &Path) -> Option<serde_json::Value> {
    let (mut file, len) = files::open(&dir.join(names::CHECKPOINT_WEIGHTS)).ok()?;
    let (header, _) = weights_header(&mut file, len).ok()?;
    serde_json::from_str(header["__metadata__"]["state"].as_str()?).ok()
}

/// The JSON in the file at `path`, where it reads.
fn read_json(path: &Path) -> Option<serde_json::Value> {
    serde_json::from_slice(&files::read(path, STATE_LIMIT).ok()?).ok()
}

/// Refuses the checkpoint in `dir` where its `checkpoint.json` is not the state its weights
/// record (nor the JSON a save stopped between its renames left waiting), as loading it would:
/// said before its settings are compared with anything, since they are then another save's (a
/// weights file copied in from another run would otherwise read as settings edited since).
/// Anything that does not read is left to the loader.
pub fn check_pair(dir: &Path) -> Result<()> {
    let json_path = dir.join(names::CHECKPOINT_STATE);
    match (recorded_state(dir), read_json(&json_path)) {
        (Some(recorded), Some(json)) if !agrees(&recorded, &json, read_json(&dir.join(PENDING_JSON)).as_ref()) => {
            Err(unusable(&json_path, MISMATCH))
        }
        _ => Ok(()),
    }
}

/// Whether `checkpoint.json` (`json`), or the JSON waiting to be renamed into its place, is the
/// state the weights file records: the one a save stopped between its two renames was about to
/// put in place counts as well.
fn agrees(recorded: &serde_json::Value, json: &serde_json::Value, pending: Option<&serde_json::Value>) -> bool {
    recorded == json || pending == Some(recorded)
}

/// Why a checkpoint whose two files disagree is refused.
const MISMATCH: &str =
    "it does not match the state recorded in checkpoint.safetensors (edited by hand, or from another run)";

/// The most a checkpoint's JSON (its state, and the safetensors header that repeats it) may hold.
const STATE_LIMIT: u64 = 1 << 28;

/// The header of a safetensors file of `len` bytes, read from its start, and the length its
/// tensors' offsets give the whole file.
fn weights_header(file: &mut std::fs::File, len: u64) -> std::io::Result<(serde_json::Value, u64)> {
    use std::io::{Error as IoError, ErrorKind, Read};
    let short = |why: String| IoError::new(ErrorKind::InvalidData, why);
    let mut n = [0u8; 8];
    file.read_exact(&mut n).map_err(|_| short(format!("it holds {len} bytes, too few for a header")))?;
    // safetensors: the header's length in eight little-endian bytes, then the header (JSON).
    let n = u64::from_le_bytes(n);
    if n > STATE_LIMIT || n > len.saturating_sub(8) {
        return Err(short(format!("its header claims {n} bytes of the {len} it holds")));
    }
    let mut header = vec![0u8; n as usize];
    file.read_exact(&mut header)?;
    let header: serde_json::Value =
        serde_json::from_slice(&header).map_err(|e| short(format!("its header is not JSON ({e})")))?;
    let end =
        header.as_object().into_iter().flatten().filter_map(|(_, t)| t["data_offsets"][1].as_u64()).max().unwrap_or(0);
    Ok((header, 8 + n + end))
}

/// The bytes of the weights file at `path`, refused where its length is not the one its header
/// gives (a file cut short, grown, or a device).
fn read_weights(path: &Path) -> std::io::Result<Vec<u8>> {
    let (mut file, len) = files::open(path)?;
    let (_, want) = weights_header(&mut file, len)?;
    if want != len {
        let why = format!("it holds {len} bytes where its header says {want}");
        return Err(std::io::Error::new(std::io::ErrorKind::InvalidData, why));
    }
    files::read(path, len)
}

/// Read the checkpoint in `dir` back into a fresh agent on `be`.
pub fn load<B: Backend>(be: &B, dir: &Path) -> Result<(Agent<B>, CheckpointState)> {
    load_with(be, dir, &[]).map(|l| (l.agent, l.state))
}

/// Read the checkpoint in `dir` back into a fresh agent on `be`, with the extra tensors named.
/// Refused: a state that does not fit its weights or its settings, and values that are not
/// finite.
pub fn load_with<B: Backend>(be: &B, dir: &Path, extra_names: &[&str]) -> Result<Loaded<B>> {
    load_from(be, &CheckpointBytes::read(dir)?, dir, extra_names)
}

/// A checkpoint's files as read from its folder, before anything in them is trusted.
pub struct CheckpointBytes {
    /// `checkpoint.json` (or, where a first save stopped between its two renames, the JSON
    /// waiting in `checkpoint.json.tmp`).
    pub json: Vec<u8>,
    /// `checkpoint.json.tmp`, where there is one.
    pub pending: Option<Vec<u8>>,
    /// `checkpoint.safetensors`.
    pub weights: Vec<u8>,
}

/// A checkpoint refused: which of its files, and why.
fn unusable(path: &Path, why: impl std::fmt::Display) -> Error {
    Error::Checkpoint(format!("{} is not a usable checkpoint: {why}", path.display()))
}

impl CheckpointBytes {
    /// The files of the checkpoint in `dir`: regular files, the weights of the length their
    /// header gives.
    pub fn read(dir: &Path) -> Result<Self> {
        // A checkpoint is named by its run's folder; a path to one of its files, or to nothing,
        // is said as such rather than as a file missing inside it.
        if let Some(why) = super::no_folder_at(dir) {
            return Err(Error::Checkpoint(why));
        }
        if let Some(absent) = Absent::in_folder(dir) {
            return Err(Error::Checkpoint(absent.sentence(dir)));
        }
        let pending = files::read(dir.join(PENDING_JSON), STATE_LIMIT);
        let json = match (files::read(dir.join(names::CHECKPOINT_STATE), STATE_LIMIT), &pending) {
            (Ok(json), _) => json,
            (Err(_), Ok(waiting)) => waiting.clone(),
            (Err(e), Err(_)) => return Err(unusable(&dir.join(names::CHECKPOINT_STATE), e)),
        };
        let weights = read_weights(&dir.join(names::CHECKPOINT_WEIGHTS))
            .map_err(|e| unusable(&dir.join(names::CHECKPOINT_WEIGHTS), e))?;
        Ok(Self { json, pending: pending.ok(), weights })
    }
}

/// Which of a checkpoint's two files a run folder lacks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Absent {
    /// Both: the run has not saved its first checkpoint.
    Both,
    /// `checkpoint.json`, beside the weights, with no state waiting in `checkpoint.json.tmp`.
    State,
    /// `checkpoint.safetensors`, beside `checkpoint.json`.
    Weights,
}

impl Absent {
    /// What the run folder `dir` lacks of its checkpoint, if anything. [`save`] writes the JSON
    /// to `checkpoint.json.tmp` before the weights move into place, so a first save stopped
    /// before them leaves that file alone: still no checkpoint. Once the weights are in place,
    /// that file stands for `checkpoint.json` until it is renamed.
    pub fn in_folder(dir: &Path) -> Option<Self> {
        let state = dir.join(names::CHECKPOINT_STATE).exists();
        match (state, dir.join(names::CHECKPOINT_WEIGHTS).exists()) {
            (_, true) if state || dir.join(PENDING_JSON).exists() => None,
            (_, true) => Some(Self::State),
            (true, false) => Some(Self::Weights),
            (false, false) => Some(Self::Both),
        }
    }

    /// That said of the run folder `dir`, in one sentence.
    pub fn sentence(self, dir: &Path) -> String {
        let (state, weights) = (dir.join(names::CHECKPOINT_STATE), dir.join(names::CHECKPOINT_WEIGHTS));
        let (gone, there) = match self {
            Self::Both => {
                return format!(
                    "{} holds no checkpoint yet (a run writes its first after --checkpoint-every rounds)",
                    dir.display()
                )
            }
            Self::State => (state, weights),
            Self::Weights => (weights, state),
        };
        format!(
            "{} is missing beside {}: it was moved or removed since the checkpoint was saved",
            gone.display(),
            there.display()
        )
    }
}

/// A checkpoint read from its files' bytes (those of the folder `dir`, which errors name) into
/// a fresh agent on `be`, with the extra tensors named. Any bytes at all are refused with a
/// sentence or loaded, never a panic.
pub fn load_from<B: Backend>(be: &B, files: &CheckpointBytes, dir: &Path, extra_names: &[&str]) -> Result<Loaded<B>> {
    let json_path = dir.join(names::CHECKPOINT_STATE);
    let weights_path = dir.join(names::CHECKPOINT_WEIGHTS);
    let bad = |what: &Path, why: String| unusable(what, why);
    let json: serde_json::Value = serde_json::from_slice(&files.json).map_err(|e| bad(&json_path, e.to_string()))?;
    let bytes = &files.weights;
    let (_, meta) = SafeTensors::read_metadata(bytes).map_err(|e| bad(&weights_path, e.to_string()))?;
    let tensors = SafeTensors::deserialize(bytes).map_err(|e| bad(&weights_path, e.to_string()))?;
    // The weights file's own record of the state is the one that counts; the JSON must agree.
    let recorded = meta.metadata().as_ref().and_then(|m| m.get("state"));
    let state_value = match recorded {
        Some(s) => {
            let v: serde_json::Value = serde_json::from_str(s).map_err(|e| bad(&weights_path, e.to_string()))?;
            // A JSON waiting to be renamed is the one a save stopped between its two renames
            // was about to put in place.
            let pending = files.pending.as_ref().and_then(|t| serde_json::from_slice::<serde_json::Value>(t).ok());
            if !agrees(&v, &json, pending.as_ref()) {
                return Err(bad(&json_path, MISMATCH.into()));
            }
            v
        }
        None => json,
    };
    let state: CheckpointState = serde_json::from_value(state_value).map_err(|e| bad(&json_path, e.to_string()))?;
    if !(1..=FORMAT).contains(&state.format) {
        return Err(bad(&json_path, format!("format {} (this build reads formats 1 to {FORMAT})", state.format)));
    }
    check_fits(&state).map_err(|why| bad(&json_path, why))?;
    let read = |name: &str| -> Result<(Vec<usize>, Vec<f32>)> {
        let view = tensors.tensor(name).map_err(|_| bad(&weights_path, format!("tensor {name} is missing")))?;
        if view.dtype() != Dtype::F32 {
            return Err(bad(&weights_path, format!("tensor {name} is {:?}, expected F32", view.dtype())));
        }
        let data: Vec<f32> =
            view.data().chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect();
        if let Some(x) = data.iter().find(|x| !x.is_finite()) {
            return Err(bad(&weights_path, format!("tensor {name} holds {x}")));
        }
        if let Some(want) = state.checksums.get(name) {
            if checksum(view.data()) != *want {
                return Err(bad(
                    &weights_path,
                    format!("tensor {name} does not match its checksum (the file was damaged or edited)"),
                ));
            }
        }
        Ok((view.shape().to_vec(), data))
    };
    let mut agent = Agent::new(be, state.agent.clone());
    let fill = |name: String, t: &mut B::Tensor| -> Result<()> {
        if state.format == 1 && name.starts_with("log_alpha.adam") {
            return Ok(());
        }
        let (shape, data) = read(&name)?;
        let want = be.shape(t);
        if shape != want {
            return Err(bad(&weights_path, format!("tensor {name} is {shape:?}, expected {want:?}")));
        }
        be.overwrite(t, &data);
        Ok(())
    };
    visit_mut(&mut agent, state.format, fill)?;
    agent.actor_opt.t = state.adam_steps[0];
    agent.critic_opt.t = state.adam_steps[1];
    // V steps whenever the critics do.
    if let Some(value) = &mut agent.value {
        value.opt.t = state.adam_steps[1];
    }
    agent.disc_opt.t = state.adam_steps[2];
    agent.alpha_opt.t = state.adam_steps[3];
    agent.updates = state.updates;
    let extras = extra_names.iter().map(|&n| Ok((n.to_string(), read(n)?))).collect::<Result<_>>()?;
    Ok(Loaded { agent, state, extras })
}

/// Whether a state is one this run could have written: its skills within its settings, its
/// networks the size its environment needs.
fn check_fits(state: &CheckpointState) -> std::result::Result<(), String> {
    let (cfg, agent) = (&state.config, &state.agent);
    if agent.max_skills != cfg.max_skills || agent.hidden != cfg.hidden || agent.runs != 1 {
        return Err("its networks' sizes are not those of its settings".into());
    }
    if state.n_skills < 1 || state.n_skills > cfg.max_skills {
        return Err(format!("it has {} skills active, outside 1..={} (--max-skills)", state.n_skills, cfg.max_skills));
    }
    let spec = cfg.env.spec(cfg.env_options()).map_err(|e| e.to_string())?;
    if cfg.disc_columns(&spec).ok().as_ref() != Some(&agent.disc_columns) {
        return Err("its discriminator's features are not those its settings choose".into());
    }
    if (spec.obs_dim(), spec.act_dim()) != (agent.obs_dim, agent.act_dim) {
        return Err(format!(
            "its networks take {} observations and give {} actions, but {} has {} and {}",
            agent.obs_dim,
            agent.act_dim,
            cfg.env,
            spec.obs_dim(),
            spec.act_dim()
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Each mix of a checkpoint's files is read as what it is: a first save stopped before its
    /// weights (the JSON alone, waiting) is no checkpoint; one stopped between its two renames
    /// (new weights, the JSON waiting) is whole; a file removed is named.
    #[test]
    fn what_a_folder_lacks_of_its_checkpoint() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        let put = |name: &str| std::fs::write(d.join(name), b"x").unwrap();
        let drop = |name: &str| std::fs::remove_file(d.join(name)).unwrap();
        assert_eq!(Absent::in_folder(d), Some(Absent::Both));
        put(PENDING_JSON);
        assert_eq!(Absent::in_folder(d), Some(Absent::Both), "a first save stopped before its weights");
        put(names::CHECKPOINT_WEIGHTS);
        assert_eq!(Absent::in_folder(d), None, "a save stopped between its two renames");
        drop(PENDING_JSON);
        assert_eq!(Absent::in_folder(d), Some(Absent::State));
        put(names::CHECKPOINT_STATE);
        assert_eq!(Absent::in_folder(d), None);
        drop(names::CHECKPOINT_WEIGHTS);
        assert_eq!(Absent::in_folder(d), Some(Absent::Weights));
        let said = Absent::Weights.sentence(d);
        assert!(said.contains("checkpoint.safetensors is missing beside") && said.ends_with("was saved"), "{said}");
    }
}
