//! The operations SAC + DIAYN need, as op-family traits that [`Backend`] gathers.
//!
//! Every tensor is three-dimensional, `[P, rows, cols]`, with a leading run axis `P`: run `p` of
//! an operation uses run `p` of every operand. Twin critics are one network with `2P` runs
//! (critic `c` of run `p` at index `c·P + p`), and several independent runs can share one call.
//! Backward passes are explicit: each forward operation has its backward beside it.

pub mod cpu;
#[cfg(feature = "gpu")]
pub mod gpu;

pub use cpu::CpuBackend;

use crate::rng::{AxisKey, RngKey, RowDraw};

/// log σ is clamped to [-20, 2] (as in the SAC reference implementation) so σ stays usable.
pub const LOG_STD_MIN: f64 = -20.0;
/// Upper end of the log σ clamp.
pub const LOG_STD_MAX: f64 = 2.0;

/// Which GPU kernel computes the matrix products (`bench --gpu-product`, for tuning).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum GpuProduct {
    /// The register-tiled kernel for outputs of at least 64×64, the 16×16 kernel otherwise.
    #[default]
    Auto,
    /// The register-tiled kernel (64×64 outputs per workgroup) for every product.
    Tiled,
    /// The 16×16 kernel (one output per thread) for every product.
    Small,
}

/// A tensor shape `[runs, rows, cols]`.
pub type Shape = [usize; 3];

/// The activation applied after a linear layer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Activation {
    /// No activation.
    Identity,
    /// max(0, x).
    Relu,
}

/// Gradients of a linear layer's parameters.
pub struct LinearGrads<T> {
    /// dL/dW, `[P, in, out]`.
    pub weight: T,
    /// dL/db, `[P, 1, out]`.
    pub bias: T,
}

/// Whether [`LinearOps::linear_backward`] computes dL/dx (a network's first layer needs it only
/// where the gradient of the network's input is wanted).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InputGrad {
    /// dL/dx computed and returned.
    Computed,
    /// dL/dx neither computed nor returned.
    Skipped,
}

/// What [`SoftmaxOps::log_softmax_pick`] picks for each row's skill z.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Pick {
    /// log q(z|s).
    LogQ,
    /// DIAYN's pseudo-reward log q(z|s) − log p(z), which is log q(z|s) + ln n for n skills
    /// drawn uniformly.
    PseudoReward,
}

/// [`LinearOps::linear_backward`] of a layer seen alone (as tests do): dL/dx when `dx` asks, and
/// the parameter gradients in a group of their own.
pub fn linear_backward_alone<B: Backend>(
    be: &B,
    x: &B::Tensor,
    w: &B::Tensor,
    y: &B::Tensor,
    dy: &B::Tensor,
    act: Activation,
    dx: InputGrad,
) -> (Option<B::Tensor>, LinearGrads<B::Tensor>) {
    let [p, _, out] = be.shape(w);
    let mut group = be.output_group(&[be.shape(w), [p, 1, out]]);
    let [weight, bias] = &mut group[..] else { unreachable!("two members") };
    let dx = be.linear_backward(x, w, y, dy, act, dx, Some(LinearGrads { weight, bias }));
    let (bias, weight) = (group.pop(), group.pop());
    (dx, LinearGrads { weight: weight.expect("two members"), bias: bias.expect("two members") })
}

/// Hyperparameters of one Adam step.
#[derive(Debug, Clone, Copy)]
pub struct AdamStep {
    /// Learning rate.
    pub lr: f32,
    /// First-moment decay.
    pub beta1: f32,
    /// Second-moment decay.
    pub beta2: f32,
    /// Denominator offset.
    pub eps: f32,
    /// The step number, from 1 (for bias correction).
    pub t: u64,
}

impl AdamStep {
    /// The bias corrections `1 − β1^t` and `1 − β2^t` of the moments.
    pub fn bias_corrections(&self) -> (f64, f64) {
        (1.0 - (self.beta1 as f64).powi(self.t as i32), 1.0 - (self.beta2 as f64).powi(self.t as i32))
    }
}

/// A device that runs the batched operations of SAC + DIAYN: the op families below, each
/// implemented in its family's own file on either side (`cpu/<family>.rs`;
/// `gpu/kernels/<family>.rs` beside `shaders/<family>.wgsl`, memory in `gpu/memory.rs`), and the
/// device's own controls.
///
/// Shapes are checked by each implementation; a wrong shape is a programming error and panics.
/// Generic code names only `B: Backend`; code calling a concrete backend's operations imports
/// [`prelude`].
pub trait Backend:
    MemoryOps + TensorOps + RandomOps + LinearOps + PolicyOps + LossOps + SoftmaxOps + OptimOps + Sync
{
    /// The device's name, for logs.
    fn name(&self) -> String;

    /// The most numbers one tensor may hold on this device.
    fn max_elements(&self) -> usize {
        usize::MAX
    }

    /// Hand the work recorded so far to the device (the GPU backend records operations and
    /// submits them together); a no-op where operations run as they are called.
    fn submit(&self) {}

    /// `a()` and `b()`, two pieces of work on disjoint state, side by side where the device
    /// gains by it: the CPU runs each on a core of its own, every operation inside on that core
    /// alone, where its operations would otherwise split each product over both cores and meet
    /// at every one. The results are those of `a()` then `b()`, to the bit. Elsewhere, one then
    /// the other.
    fn fork<RA: Send, RB: Send>(&self, a: impl FnOnce() -> RA + Send, b: impl FnOnce() -> RB + Send) -> (RA, RB) {
        (a(), b())
    }
}

/// Every op family, for calling a concrete backend's operations.
pub mod prelude {
    pub use super::{Backend, LinearOps, LossOps, MemoryOps, OptimOps, PolicyOps, RandomOps, SoftmaxOps, TensorOps};
}

/// Tensors made, filled and read back, alone or in groups: the host's side of the device.
pub trait MemoryOps {
    /// A tensor of `f32`-like numbers living on the device.
    type Tensor: Clone + Send + Sync;
    /// A vector of row indices living on the device.
    type Index: Send + Sync;

    /// A tensor of zeros.
    fn zeros(&self, shape: Shape) -> Self::Tensor;
    /// A tensor holding `data` (row-major, `shape` order).
    fn upload(&self, data: &[f32], shape: Shape) -> Self::Tensor;
    /// Overwrite all of `dst` with `data` (row-major), keeping where it is stored (so a member
    /// of a group stays one).
    fn overwrite(&self, dst: &mut Self::Tensor, data: &[f32]) {
        *dst = self.upload(data, self.shape(dst));
    }
    /// A copy of `t` in a buffer of its own (`Clone` of a tensor may share the device buffer,
    /// so state that is later updated in place is copied with this).
    fn duplicate(&self, t: &Self::Tensor) -> Self::Tensor;
    /// The tensor's contents, row-major.
    fn download(&self, t: &Self::Tensor) -> Vec<f32>;
    /// The contents of each of `ts`, row-major (the GPU backend waits for the device once).
    fn download_all(&self, ts: &[&Self::Tensor]) -> Vec<Vec<f32>> {
        ts.iter().map(|t| self.download(t)).collect()
    }
    /// The tensor's shape.
    fn shape(&self, t: &Self::Tensor) -> Shape;
    /// Overwrite rows `row..row + data.len() / cols` of `dst`, counting rows across its runs (run
    /// p's row i is row `p·rows + i`).
    fn write_rows(&self, dst: &mut Self::Tensor, row: usize, data: &[f32]);

    // A network's parameters, their Adam moments and their gradients are each a group: tensors
    // stored together, so that Adam and Polyak averaging can treat a whole network as one
    // operation (one dispatch on the GPU). A member of a group is an ordinary tensor otherwise.

    /// A group holding `parts` (each row-major, in its shape's order).
    fn upload_group(&self, parts: &[(&[f32], Shape)]) -> Vec<Self::Tensor> {
        parts.iter().map(|(data, shape)| self.upload(data, *shape)).collect()
    }
    /// A group of zeros of `shapes`.
    fn zeros_group(&self, shapes: &[Shape]) -> Vec<Self::Tensor> {
        shapes.iter().map(|&shape| self.zeros(shape)).collect()
    }
    /// A copy of `group` in storage of its own.
    fn duplicate_group(&self, group: &[Self::Tensor]) -> Vec<Self::Tensor> {
        group.iter().map(|t| self.duplicate(t)).collect()
    }
    /// A group of `shapes` for outputs (gradients) that operations then write in full; until
    /// then its contents are unspecified and must not be read.
    fn output_group(&self, shapes: &[Shape]) -> Vec<Self::Tensor>;
}

/// Tensors rearranged on the device: rows gathered, columns sliced and joined, runs repeated,
/// summed and picked, one-hot codes, a scalar added.
pub trait TensorOps: MemoryOps {
    /// Rows `idx` of run 0 of `src`, as a `[1, idx.len(), cols]` tensor.
    fn gather_rows(&self, src: &Self::Tensor, idx: &Self::Index) -> Self::Tensor;
    /// Columns `start..start + len` of every row.
    fn slice_cols(&self, t: &Self::Tensor, start: usize, len: usize) -> Self::Tensor;
    /// The tensors side by side along the columns (equal runs and rows).
    fn concat_cols(&self, parts: &[&Self::Tensor]) -> Self::Tensor;
    /// `times` copies of `t` along the run axis (copy `c` at runs `c·P..(c+1)·P`).
    fn repeat_runs(&self, t: &Self::Tensor, times: usize) -> Self::Tensor;
    /// `repeat_runs(concat_cols(parts), times)`, which a backend may do in one step (the twin
    /// critics' inputs).
    fn concat_cols_repeated(&self, parts: &[&Self::Tensor], times: usize) -> Self::Tensor {
        self.repeat_runs(&self.concat_cols(parts), times)
    }
    /// The sum of the `times` groups of runs of `t`: the backward of [`TensorOps::repeat_runs`].
    fn sum_runs(&self, t: &Self::Tensor, times: usize) -> Self::Tensor;
    /// `slice_cols(sum_runs(t, times), start, len)`, which a backend may do in one step (the
    /// actor's gradient from both critics' input gradients).
    fn sum_runs_cols(&self, t: &Self::Tensor, times: usize, start: usize, len: usize) -> Self::Tensor {
        self.slice_cols(&self.sum_runs(t, times), start, len)
    }
    /// One-hot rows of `width` columns from the integer labels `z` (`[P, B, 1]`).
    fn one_hot(&self, z: &Self::Tensor, width: usize) -> Self::Tensor;
    /// `t ‖ one_hot(z, width)` for each `t` of `stacks` (all `[P, B, cols]`), stacked along the
    /// run axis: stack `s` at runs `s·P..(s+1)·P` (the networks' inputs `s ‖ one-hot(z)`).
    fn concat_one_hot(&self, stacks: &[&Self::Tensor], z: &Self::Tensor, width: usize) -> Self::Tensor;
    /// Runs `start..start + count` of `t` (a backend may share `t`'s storage).
    fn runs(&self, t: &Self::Tensor, start: usize, count: usize) -> Self::Tensor;
    /// `a + s`, elementwise.
    fn add_scalar(&self, a: &Self::Tensor, s: f32) -> Self::Tensor;
}

/// Random numbers drawn on the device from counter-based streams.
pub trait RandomOps: MemoryOps {
    /// Standard normal numbers: run p of the `[P, rows, cols]` result holds positions
    /// `offset..offset + rows·cols` of run p's stream `key.run(p)` (so independent runs draw
    /// what one-run agents with their seeds would).
    fn normal(&self, key: &AxisKey, offset: u64, shape: Shape) -> Self::Tensor;
    /// Two draws of [`RandomOps::normal`] for `shape = [P, rows, cols]`, the second at the
    /// positions that follow the first's, stacked along the run axis into `[2P, rows, cols]`
    /// (an update's noise).
    fn normal_pair(&self, key: &AxisKey, offset: u64, shape: Shape) -> Self::Tensor;
    /// `count` uniform row indices in `[0, upper)` at positions `offset..` of `key`'s stream.
    fn random_indices(&self, key: RngKey, offset: u64, upper: usize, count: usize) -> Self::Index;
    /// A replay batch from `blocks` of `[P, capacity, ·]`: run p's `count` rows of each block
    /// among its own first `upper` rows, as `[P, count, ·]` (so each run draws what a one-run
    /// buffer of its seed would). With replacement, at the indices
    /// `random_indices(key.run(p), offset, upper, count)`; without, at
    /// [`rng::distinct_below`](crate::rng::distinct_below)`(key.run(p), offset, i, upper)` for
    /// row i (`count ≤ upper`).
    fn sample_rows(
        &self,
        blocks: &[&Self::Tensor],
        key: &AxisKey,
        offset: u64,
        upper: usize,
        count: usize,
        draw: RowDraw,
    ) -> Vec<Self::Tensor>;
}

/// Linear layers and their backward.
pub trait LinearOps: MemoryOps {
    /// `act(x · W + b)` for `x: [P, B, in]`, `W: [P, in, out]`, `b: [P, 1, out]`; or for `x` of
    /// `m·P` runs, stacked inputs of the same network, run `r` using run `r mod P` of `W` and
    /// `b`.
    fn linear(&self, x: &Self::Tensor, w: &Self::Tensor, b: &Self::Tensor, act: Activation) -> Self::Tensor;
    /// Backward of [`LinearOps::linear`] given its input `x`, output `y` and `dy = dL/dy`: returns
    /// dL/dx where `dx` asks for it, and writes the parameter gradients into `grads` when given (tensors
    /// of the weight's and bias's shapes, such as members of an [`MemoryOps::output_group`]).
    #[allow(clippy::too_many_arguments)]
    fn linear_backward(
        &self,
        x: &Self::Tensor,
        w: &Self::Tensor,
        y: &Self::Tensor,
        dy: &Self::Tensor,
        act: Activation,
        dx: InputGrad,
        grads: Option<LinearGrads<&mut Self::Tensor>>,
    ) -> Option<Self::Tensor>;
}

/// The actor's tanh-squashed Gaussian.
pub trait PolicyOps: MemoryOps {
    /// Tanh-squashed Gaussian from the actor's head `[P, B, 2A]` (means, then log σ clamped to
    /// [-20, 2]) and noise `eps: [P, B, A]`: returns the actions `tanh(μ + σ·eps)` and their
    /// log-probabilities `[P, B, 1]`.
    fn tanh_gaussian(&self, head: &Self::Tensor, eps: &Self::Tensor) -> (Self::Tensor, Self::Tensor);
    /// The actions `tanh(μ)` of the head (evaluation, Diverse2 under paper rules).
    fn tanh_mean(&self, head: &Self::Tensor) -> Self::Tensor;
    /// Backward of [`PolicyOps::tanh_gaussian`]: dL/dhead from dL/daction and dL/dlogp.
    fn tanh_gaussian_backward(
        &self,
        head: &Self::Tensor,
        eps: &Self::Tensor,
        d_action: &Self::Tensor,
        d_logp: &Self::Tensor,
    ) -> Self::Tensor;
}

/// The critics' and the actor's losses and targets, and per-run means.
pub trait LossOps: MemoryOps {
    /// Soft Bellman target `r + γ(1 − done)(min_i Q'_i(s', a') − α log π(a'|s'))` from both target
    /// critics' values `q_next: [2P, B, 1]`, with α = exp(`log_alpha`); the others are `[P, B, 1]`
    /// but `log_alpha: [P, 1, 1]`.
    #[allow(clippy::too_many_arguments)]
    fn soft_target(
        &self,
        reward: &Self::Tensor,
        done: &Self::Tensor,
        q_next: &Self::Tensor,
        logp_next: &Self::Tensor,
        log_alpha: &Self::Tensor,
        gamma: f32,
    ) -> Self::Tensor;
    /// The state value's target under the SAC v1 learner, `min_i Q_i(s, a) − α log π(a|s)`, from
    /// both critics' values `q: [2P, B, 1]` at actions a ~ π(·|s) and their log-probabilities
    /// `logp: [P, B, 1]`, with α = exp(`log_alpha`, `[P, 1, 1]`).
    fn soft_value(&self, q: &Self::Tensor, logp: &Self::Tensor, log_alpha: &Self::Tensor) -> Self::Tensor;
    /// The critics' target under the SAC v1 learner, `r + γ(1 − done) V'(s')`, from the target
    /// state value `v_next` of s'; all three `[P, B, 1]`.
    fn value_target(
        &self,
        reward: &Self::Tensor,
        done: &Self::Tensor,
        v_next: &Self::Tensor,
        gamma: f32,
    ) -> Self::Tensor;
    /// The mean-squared errors to `target` (`[P, B, 1]`) of one network's values or of both twin
    /// critics', `q: [c·P, B, 1]` with c = 1 or 2, summed over the c: returns the loss `[P, 1, 1]`
    /// and dL/dq, shaped as q.
    fn mse(&self, q: &Self::Tensor, target: &Self::Tensor) -> (Self::Tensor, Self::Tensor);
    /// The actor's loss `mean(α log π − min_i Q_i)` from both critics' values `q: [2P, B, 1]` and
    /// α = exp(`log_alpha`), `[P, 1, 1]`:
    /// returns the loss `[P, 1, 1]`, dL/dlogp and dL/dq (`[2P, B, 1]`: each row's gradient goes
    /// to the smaller critic, the first on ties).
    fn actor_loss(
        &self,
        logp: &Self::Tensor,
        q: &Self::Tensor,
        log_alpha: &Self::Tensor,
    ) -> (Self::Tensor, Self::Tensor, Self::Tensor);
    /// Gradient of the temperature loss `−mean(log α · (log π + target_entropy))` with respect
    /// to `log α`, `[P, 1, 1]`.
    fn alpha_grad(&self, logp: &Self::Tensor, target_entropy: f32) -> Self::Tensor;
    /// The mean over rows and columns of each run, `[P, 1, 1]`.
    fn mean(&self, t: &Self::Tensor) -> Self::Tensor;
}

/// The discriminator's softmax.
pub trait SoftmaxOps: MemoryOps {
    /// For logits `[P, B, K]`, labels `z: [P, B, 1]` and each run's skills `skills: [P, 1, 2]`
    /// (softmax width w and ln n, see the algorithm's `Skills`), with run p's
    /// softmax over its first w columns: what `pick` asks for (log q(z|s), or that plus ln n), and whether
    /// `argmax q = z` (1 or 0), both `[P, B, 1]`.
    fn log_softmax_pick(
        &self,
        logits: &Self::Tensor,
        z: &Self::Tensor,
        skills: &Self::Tensor,
        pick: Pick,
    ) -> (Self::Tensor, Self::Tensor);
    /// Softmax cross-entropy over each run's first w columns (`skills` as for
    /// [`SoftmaxOps::log_softmax_pick`]), averaged over rows: the loss `[P, 1, 1]` and dL/dlogits
    /// (zero beyond w).
    fn softmax_cross_entropy(
        &self,
        logits: &Self::Tensor,
        z: &Self::Tensor,
        skills: &Self::Tensor,
    ) -> (Self::Tensor, Self::Tensor);
}

/// Adam steps and Polyak averaging over groups.
pub trait OptimOps: MemoryOps {
    /// One Adam step on each of `params` with the gradient of the same index, moments `m` and
    /// `v` updated in place (all four usually groups of one network).
    fn adam(
        &self,
        params: &mut [Self::Tensor],
        grads: &[Self::Tensor],
        m: &mut [Self::Tensor],
        v: &mut [Self::Tensor],
        step: AdamStep,
    );
    /// Polyak averaging `target ← (1 − τ) target + τ source` of each tensor of `targets` towards
    /// the source of the same index.
    fn polyak(&self, targets: &mut [Self::Tensor], sources: &[Self::Tensor], tau: f32);
}
