//! The GPU backend: every operation is a WGSL compute kernel from `shaders/`, run through wgpu.
//!
//! Operations are recorded into one command encoder as they are called; nothing is submitted
//! until the host needs a number back ([`MemoryOps::download`]) or writes into a tensor, so an
//! iteration of the training loop is three submissions: the actor's pass, whose actions the host
//! waits for, the discriminator's scores of s' (waited for too), and the iteration's updates.
//! The host reads back only actions, those scores and logged scalars. Tensors, parameters, Adam
//! moments and the replay buffer live in device buffers; each network's parameters, moments and
//! gradients are groups, one buffer each, whose members are bound at aligned offsets.

mod device;
mod kernels;
mod memory;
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
use pipelines::{Kernel, Module, QuickMap};
pub use profiler::KernelTime;
use recorder::Recorder;
pub use shaders::{entry_bindings, shader_source, ParamLayout, COMMON, PARAMS_BYTES, SHADERS};

use super::{Backend, GpuProduct, MemoryOps, Shape};

/// f32 numbers in a device buffer, with their shape: the whole buffer, or one member of a group
/// stored together (see [`MemoryOps::upload_group`]).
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
}
