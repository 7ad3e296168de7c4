//! The GPU backend: every operation is a WGSL compute kernel from `shaders/`, run through wgpu.
//!
//! Operations are recorded into one command encoder as they are called; nothing is submitted
//! until the host needs a number back ([`Backend::download`]) or writes into a tensor, so an
//! iteration of the training loop is three submissions: the actor's pass, whose actions the host
//! waits for, the discriminator's scores of s' (waited for too), and the iteration's updates.
//! The host reads back only actions, those scores and logged scalars. Tensors, parameters, Adam
//! moments and the replay buffer live in device buffers; each network's parameters, moments and
//! gradients are groups, one buffer each, whose members are bound at aligned offsets.

mod device;
mod kernels;
mod pipelines;
mod pool;
mod profiler;
mod recorder;
mod shaders;

use std::collections::HashMap;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};

pub use device::{adapters, quiet_vulkan_layers, AdapterSummary, GpuContext};
pub use kernels::param_layouts;
use kernels::{linear, loss, optim, policy, random, softmax, tensor};
use pipelines::{Kernel, Module, QuickMap};
pub use profiler::KernelTime;
use recorder::Recorder;
pub use shaders::{entry_bindings, shader_source, ParamLayout, COMMON, PARAMS_BYTES, SHADERS};

use super::{Activation, AdamStep, Backend, LinearGrads, Shape};
use crate::backend::GpuProduct;
use crate::rng::{AxisKey, RngKey, RowDraw};

/// f32 numbers in a device buffer, with their shape: the whole buffer, or one member of a group
/// stored together (see [`Backend::upload_group`]).
#[derive(Debug, Clone)]
pub struct GpuTensor {
    buf: Arc<wgpu::Buffer>,
    /// Where the numbers start in `buf`, in bytes.
    offset: u64,
    shape: Shape,
}

impl GpuTensor {
    fn len(&self) -> usize {
        self.shape.iter().product()
    }

    fn bytes(&self) -> u64 {
        (self.len() * 4) as u64
    }

    /// The bytes of `buf` this tensor binds.
    fn binding(&self) -> Binding {
        ((*self.buf).clone(), self.offset, self.bytes())
    }
}

/// A buffer and the byte range (offset, size) of it that a dispatch binds.
type Binding = (wgpu::Buffer, u64, u64);

/// The GPU device running the kernels.
pub struct GpuBackend {
    ctx: Arc<GpuContext>,
    kernels: Mutex<QuickMap<(&'static str, &'static str), Arc<Kernel>>>,
    /// Each kernel file's module and the bindings each of its entry points uses.
    modules: Mutex<HashMap<&'static str, Module>>,
    /// Bind group and pipeline layouts by the bindings they hold (bit i: binding i).
    layouts: Mutex<HashMap<u8, (wgpu::BindGroupLayout, wgpu::PipelineLayout)>>,
    recorder: Mutex<Recorder>,
    /// Every dispatch's parameter block of one submission, one slot each, bound at a dynamic
    /// offset.
    arena: wgpu::Buffer,
    /// The slot stride of `arena`: [`PARAMS_BYTES`] rounded up to the device's uniform
    /// offset alignment.
    slot: usize,
    /// The device's alignment of storage buffer offsets in bytes (group members and views of
    /// runs start at multiples of it).
    storage_align: u64,
    /// Buffers of operations' outputs and uploads by size in bytes; one that only the pool holds
    /// is free for reuse.
    pool: Mutex<QuickMap<u64, Vec<Arc<wgpu::Buffer>>>>,
    /// Bind groups by the bindings their layout holds and the storage buffer ranges they bind
    /// (the same recur in every update).
    bind_groups: Mutex<QuickMap<(u8, [Binding; 7]), wgpu::BindGroup>>,
    /// Read-back buffers by size in bytes.
    staging: Mutex<HashMap<u64, wgpu::Buffer>>,
    dummy_in: wgpu::Buffer,
    dummy_out: [wgpu::Buffer; 3],
    /// Dispatches and buffer copies recorded so far.
    recorded: AtomicUsize,
    /// Storage buffer ranges bound by the dispatches recorded so far.
    bound: AtomicUsize,
    /// Submissions so far.
    submissions: AtomicUsize,
    /// Waits for the device to finish (read-backs) so far.
    waits: AtomicUsize,
    /// Which kernel computes the matrix products.
    product: GpuProduct,
    /// The seed of each run of the run axes drawn from so far, as the random kernels read them
    /// (see [`random`]).
    seed_tables: Mutex<HashMap<Vec<u64>, GpuTensor>>,
}

/// Parameter slots per submission; a longer run of dispatches submits early.
pub(crate) const ARENA_SLOTS: usize = 2048;

/// Cached bind groups beyond this many are dropped (shapes seen once, such as evaluation's).
pub(crate) const MAX_BIND_GROUPS: usize = 4096;

pub(crate) const WG: u32 = 256;
pub(crate) const MAX_GROUPS: u32 = 65535;

impl GpuBackend {
    /// A backend on `ctx`'s device.
    pub fn new(ctx: Arc<GpuContext>) -> Self {
        let d = &ctx.device;
        let dummy = || {
            d.create_buffer(&wgpu::BufferDescriptor {
                label: Some("unused"),
                size: 16,
                usage: wgpu::BufferUsages::STORAGE,
                mapped_at_creation: false,
            })
        };
        let slot = (PARAMS_BYTES as usize).next_multiple_of(d.limits().min_uniform_buffer_offset_alignment as usize);
        let arena = d.create_buffer(&wgpu::BufferDescriptor {
            label: Some("params"),
            size: (ARENA_SLOTS * slot) as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        Self {
            kernels: Mutex::default(),
            modules: Mutex::new(HashMap::new()),
            layouts: Mutex::new(HashMap::new()),
            recorder: Mutex::new(Recorder::default()),
            arena,
            slot,
            storage_align: d.limits().min_storage_buffer_offset_alignment as u64,
            pool: Mutex::default(),
            bind_groups: Mutex::default(),
            staging: Mutex::new(HashMap::new()),
            dummy_in: dummy(),
            dummy_out: [dummy(), dummy(), dummy()],
            recorded: AtomicUsize::new(0),
            bound: AtomicUsize::new(0),
            submissions: AtomicUsize::new(0),
            waits: AtomicUsize::new(0),
            product: GpuProduct::Auto,
            seed_tables: Mutex::new(HashMap::new()),
            ctx,
        }
    }

    /// This backend with `product` computing every matrix product (for tuning and tests).
    pub fn with_product(self, product: GpuProduct) -> Self {
        Self { product, ..self }
    }

    /// `seeds` on the device as the random kernels read them: each a pair of 32-bit words (low,
    /// high), uploaded once per list.
    pub(crate) fn seed_table(&self, seeds: Vec<u64>) -> GpuTensor {
        let mut tables = self.seed_tables.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(t) = tables.get(&seeds) {
            return t.clone();
        }
        let words: Vec<f32> =
            seeds.iter().flat_map(|&s| [f32::from_bits(s as u32), f32::from_bits((s >> 32) as u32)]).collect();
        let t = self.upload(&words, [1, seeds.len(), 2]);
        tables.insert(seeds, t.clone());
        t
    }

    /// The adapter's description.
    pub fn info(&self) -> &wgpu::AdapterInfo {
        &self.ctx.info
    }

    /// How many dispatches and buffer copies this backend has recorded so far (an update is a
    /// fixed sequence of them).
    pub fn recorded(&self) -> usize {
        self.recorded.load(Ordering::Relaxed)
    }

    /// How many storage buffer ranges the dispatches recorded so far have bound (each is
    /// tracked by wgpu as the work is encoded).
    pub fn bound(&self) -> usize {
        self.bound.load(Ordering::Relaxed)
    }

    /// How many submissions this backend has made so far, and how many times it waited for the
    /// device to finish (to read numbers back).
    pub fn submitted(&self) -> (usize, usize) {
        (self.submissions.load(Ordering::Relaxed), self.waits.load(Ordering::Relaxed))
    }

    /// How many pooled buffers and bind groups this backend has made so far (after the first
    /// update or rollout step, later ones reuse them all).
    pub fn made(&self) -> (usize, usize) {
        let buffers = self.pool.lock().expect("pool").values().map(Vec::len).sum();
        (buffers, self.bind_groups.lock().expect("bind groups").len())
    }

    /// Workgroups for `n` invocations of a 1-D kernel, tiled over y beyond 65535 in x.
    pub(crate) fn groups_1d(n: usize) -> [u32; 3] {
        let g = (n as u32).div_ceil(WG).max(1);
        if g <= MAX_GROUPS {
            [g, 1, 1]
        } else {
            [MAX_GROUPS, g.div_ceil(MAX_GROUPS), 1]
        }
    }

    pub(crate) fn check(cond: bool, what: &str) {
        assert!(cond, "shape mismatch: {what}");
    }
}

impl Backend for GpuBackend {
    type Tensor = GpuTensor;
    type Index = GpuTensor;

    fn max_elements(&self) -> usize {
        let l = self.ctx.device.limits();
        (l.max_storage_buffer_binding_size.min(l.max_buffer_size) / 4) as usize
    }

    fn submit(&self) {
        self.flush();
        // Let finished work release its buffers without waiting for the rest.
        let _ = self.ctx.device.poll(wgpu::PollType::Poll);
    }

    fn name(&self) -> String {
        let i = &self.ctx.info;
        format!("gpu ({}, {:?}, {:?})", i.name, i.backend, i.device_type)
    }

    fn zeros(&self, shape: Shape) -> GpuTensor {
        // wgpu zero-initialises new buffers (pooled ones hold old contents).
        GpuTensor { buf: Arc::new(self.buffer(shape.iter().product())), offset: 0, shape }
    }

    fn upload_group(&self, parts: &[(&[f32], Shape)]) -> Vec<GpuTensor> {
        pool::upload_group(self, parts)
    }

    fn zeros_group(&self, shapes: &[Shape]) -> Vec<GpuTensor> {
        pool::zeros_group(self, shapes)
    }

    fn duplicate_group(&self, group: &[GpuTensor]) -> Vec<GpuTensor> {
        pool::duplicate_group(self, group)
    }

    fn output_group(&self, shapes: &[Shape]) -> Vec<GpuTensor> {
        pool::output_group(self, shapes)
    }

    fn upload(&self, data: &[f32], shape: Shape) -> GpuTensor {
        Self::check(data.len() == shape.iter().product::<usize>(), "upload data length");
        let t = self.tensor(shape);
        self.write(&t, 0, data);
        t
    }

    fn overwrite(&self, dst: &mut GpuTensor, data: &[f32]) {
        Self::check(data.len() == dst.len(), "overwrite data length");
        self.write(dst, 0, data);
    }

    fn download(&self, t: &GpuTensor) -> Vec<f32> {
        self.download_all(&[t]).pop().expect("one tensor read")
    }

    fn download_all(&self, ts: &[&GpuTensor]) -> Vec<Vec<f32>> {
        pool::download_all(self, ts)
    }

    fn duplicate(&self, t: &GpuTensor) -> GpuTensor {
        self.repeat_runs(t, 1)
    }

    fn shape(&self, t: &GpuTensor) -> Shape {
        t.shape
    }

    fn write_rows(&self, dst: &mut GpuTensor, row: usize, data: &[f32]) {
        let cols = dst.shape[2];
        Self::check(data.len().is_multiple_of(cols) && row * cols + data.len() <= dst.len(), "write_rows");
        self.write(dst, row * cols, data);
    }

    fn gather_rows(&self, src: &GpuTensor, idx: &GpuTensor) -> GpuTensor {
        tensor::gather_rows(self, src, idx)
    }

    fn slice_cols(&self, t: &GpuTensor, start: usize, len: usize) -> GpuTensor {
        tensor::slice_cols(self, t, start, len)
    }

    fn concat_cols(&self, parts: &[&GpuTensor]) -> GpuTensor {
        tensor::concat_cols(self, parts)
    }

    fn concat_cols_repeated(&self, parts: &[&GpuTensor], times: usize) -> GpuTensor {
        tensor::concat_cols_repeated(self, parts, times)
    }

    fn concat_one_hot(&self, stacks: &[&GpuTensor], z: &GpuTensor, width: usize) -> GpuTensor {
        tensor::concat_one_hot(self, stacks, z, width)
    }

    fn runs(&self, t: &GpuTensor, start: usize, count: usize) -> GpuTensor {
        tensor::runs(self, t, start, count)
    }

    fn repeat_runs(&self, t: &GpuTensor, times: usize) -> GpuTensor {
        tensor::repeat_runs(self, t, times)
    }

    fn sum_runs(&self, t: &GpuTensor, times: usize) -> GpuTensor {
        tensor::sum_runs(self, t, times)
    }

    fn sum_runs_cols(&self, t: &GpuTensor, times: usize, start: usize, len: usize) -> GpuTensor {
        tensor::sum_runs_cols(self, t, times, start, len)
    }

    fn one_hot(&self, z: &GpuTensor, width: usize) -> GpuTensor {
        tensor::one_hot(self, z, width)
    }

    fn mean(&self, t: &GpuTensor) -> GpuTensor {
        loss::mean(self, t)
    }

    fn normal(&self, key: &AxisKey, offset: u64, shape: Shape) -> GpuTensor {
        random::normal(self, key, offset, shape)
    }

    fn normal_pair(&self, key: &AxisKey, offset: u64, shape: Shape) -> GpuTensor {
        random::normal_pair(self, key, offset, shape)
    }

    fn random_indices(&self, key: RngKey, offset: u64, upper: usize, count: usize) -> GpuTensor {
        random::random_indices(self, key, offset, upper, count)
    }

    fn sample_rows(
        &self,
        blocks: &[&GpuTensor],
        key: &AxisKey,
        offset: u64,
        upper: usize,
        count: usize,
        draw: RowDraw,
    ) -> Vec<GpuTensor> {
        random::sample_rows(self, blocks, key, offset, upper, count, draw)
    }

    fn linear(&self, x: &GpuTensor, w: &GpuTensor, b: &GpuTensor, act: Activation) -> GpuTensor {
        linear::linear(self, x, w, b, act)
    }

    fn linear_backward(
        &self,
        x: &GpuTensor,
        w: &GpuTensor,
        y: &GpuTensor,
        dy: &GpuTensor,
        act: Activation,
        want_dx: bool,
        into: Option<LinearGrads<&mut GpuTensor>>,
    ) -> Option<GpuTensor> {
        linear::linear_backward(self, x, w, y, dy, act, want_dx, into)
    }

    fn tanh_gaussian(&self, head: &GpuTensor, eps: &GpuTensor) -> (GpuTensor, GpuTensor) {
        policy::tanh_gaussian(self, head, eps)
    }

    fn tanh_mean(&self, head: &GpuTensor) -> GpuTensor {
        policy::tanh_mean(self, head)
    }

    fn tanh_gaussian_backward(
        &self,
        head: &GpuTensor,
        eps: &GpuTensor,
        d_action: &GpuTensor,
        d_logp: &GpuTensor,
    ) -> GpuTensor {
        policy::tanh_gaussian_backward(self, head, eps, d_action, d_logp)
    }

    fn soft_target(
        &self,
        reward: &GpuTensor,
        done: &GpuTensor,
        q_next: &GpuTensor,
        logp_next: &GpuTensor,
        log_alpha: &GpuTensor,
        gamma: f32,
    ) -> GpuTensor {
        loss::soft_target(self, reward, done, q_next, logp_next, log_alpha, gamma)
    }

    fn soft_value(&self, q: &GpuTensor, logp: &GpuTensor, log_alpha: &GpuTensor) -> GpuTensor {
        loss::soft_value(self, q, logp, log_alpha)
    }

    fn value_target(&self, reward: &GpuTensor, done: &GpuTensor, v_next: &GpuTensor, gamma: f32) -> GpuTensor {
        loss::value_target(self, reward, done, v_next, gamma)
    }

    fn mse(&self, q: &GpuTensor, target: &GpuTensor) -> (GpuTensor, GpuTensor) {
        loss::mse(self, q, target)
    }

    fn actor_loss(&self, logp: &GpuTensor, q: &GpuTensor, log_alpha: &GpuTensor) -> (GpuTensor, GpuTensor, GpuTensor) {
        loss::actor_loss(self, logp, q, log_alpha)
    }

    fn alpha_grad(&self, logp: &GpuTensor, target_entropy: f32) -> GpuTensor {
        loss::alpha_grad(self, logp, target_entropy)
    }

    fn log_softmax_pick(
        &self,
        logits: &GpuTensor,
        z: &GpuTensor,
        skills: &GpuTensor,
        shifted: bool,
    ) -> (GpuTensor, GpuTensor) {
        softmax::log_softmax_pick(self, logits, z, skills, shifted)
    }

    fn softmax_cross_entropy(&self, logits: &GpuTensor, z: &GpuTensor, skills: &GpuTensor) -> (GpuTensor, GpuTensor) {
        softmax::softmax_cross_entropy(self, logits, z, skills)
    }

    fn add_scalar(&self, a: &GpuTensor, s: f32) -> GpuTensor {
        tensor::add_scalar(self, a, s)
    }

    fn adam(
        &self,
        params: &mut [GpuTensor],
        grads: &[GpuTensor],
        m: &mut [GpuTensor],
        v: &mut [GpuTensor],
        s: AdamStep,
    ) {
        optim::adam(self, params, grads, m, v, s)
    }

    fn polyak(&self, targets: &mut [GpuTensor], sources: &[GpuTensor], tau: f32) {
        optim::polyak(self, targets, sources, tau)
    }
}
