//! The GPU backend: every operation is a WGSL compute kernel from `shaders/`, run through wgpu.
//!
//! Operations are recorded into one command encoder as they are called; nothing is submitted
//! until the host needs a number back ([`Backend::download`]) or writes into a tensor, so an
//! iteration of the training loop is three submissions: the actor's pass, whose actions the host
//! waits for, the discriminator's scores of s' (waited for too), and the iteration's updates.
//! The host reads back only actions, those scores and logged scalars. Tensors, parameters, Adam
//! moments and the replay buffer live in device buffers; each network's parameters, moments and
//! gradients are groups, one buffer each, whose members are bound at aligned offsets.

use std::collections::HashMap;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};

use super::{Activation, AdamStep, Backend, LinearGrads, Shape};
use crate::config::GpuProduct;
use crate::error::{Error, Result};
use crate::rng::RngKey;

/// The kernel files, each compiled after `common.wgsl`.
pub const SHADERS: &[(&str, &str)] = &[
    ("linear", include_str!("../../shaders/linear.wgsl")),
    ("tensor", include_str!("../../shaders/tensor.wgsl")),
    ("policy", include_str!("../../shaders/policy.wgsl")),
    ("softmax", include_str!("../../shaders/softmax.wgsl")),
    ("optim", include_str!("../../shaders/optim.wgsl")),
    ("random", include_str!("../../shaders/random.wgsl")),
];

/// The parameter block every kernel shares (`common.wgsl`).
pub const COMMON: &str = include_str!("../../shaders/common.wgsl");

/// The full WGSL source of kernel file `name`.
pub fn shader_source(name: &str) -> Option<String> {
    SHADERS.iter().find(|(n, _)| *n == name).map(|(_, src)| format!("{COMMON}\n{src}"))
}

/// The fields of [`Params`] in order with their WGSL types, as `common.wgsl` declares them (a test
/// holds the shader to this list, and the build holds the struct's size to it).
pub const PARAMS_FIELDS: &[(&str, &str)] = &[
    ("p", "u32"),
    ("rows", "u32"),
    ("cols", "u32"),
    ("k", "u32"),
    ("a", "u32"),
    ("b", "u32"),
    ("c", "u32"),
    ("d", "u32"),
    ("f0", "f32"),
    ("f1", "f32"),
    ("f2", "f32"),
    ("f3", "f32"),
    ("e", "u32"),
    ("f", "u32"),
    ("g", "u32"),
    ("h", "u32"),
];

const _: () = assert!(std::mem::size_of::<Params>() == 4 * PARAMS_FIELDS.len());

#[repr(C)]
#[derive(Debug, Clone, Copy, Default, bytemuck::Pod, bytemuck::Zeroable)]
struct Params {
    p: u32,
    rows: u32,
    cols: u32,
    k: u32,
    a: u32,
    b: u32,
    c: u32,
    d: u32,
    f0: f32,
    f1: f32,
    f2: f32,
    f3: f32,
    e: u32,
    f: u32,
    g: u32,
    h: u32,
}

/// Which operand of a product reads as zero where ReLU's output (the tensor held) was not
/// positive: ReLU's backward folded into the products.
#[derive(Clone, Copy)]
enum Mask<'a> {
    None,
    A(&'a GpuTensor),
    B(&'a GpuTensor),
}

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

/// What `devices` lists of one adapter.
#[derive(Debug, Clone)]
pub struct AdapterSummary {
    /// The adapter's name.
    pub name: String,
    /// Vulkan, Metal, DX12, GL…
    pub backend: String,
    /// Discrete, integrated, CPU (software), virtual.
    pub device_type: String,
}

fn instance() -> wgpu::Instance {
    wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env())
}

/// Every adapter wgpu can see.
pub fn adapters() -> Vec<AdapterSummary> {
    pollster::block_on(instance().enumerate_adapters(wgpu::Backends::all()))
        .into_iter()
        .map(|a| {
            let i = a.get_info();
            AdapterSummary {
                name: i.name,
                backend: format!("{:?}", i.backend),
                device_type: format!("{:?}", i.device_type),
            }
        })
        .collect()
}

/// A compute device and its queue, separate from the work so tests can hand in their own.
pub struct GpuContext {
    /// The device.
    pub device: wgpu::Device,
    /// Its queue.
    pub queue: wgpu::Queue,
    /// What adapter it runs on.
    pub info: wgpu::AdapterInfo,
}

impl GpuContext {
    /// The best adapter for compute: a hardware GPU when one exists (`hardware_only`: or none at
    /// all), else any adapter, a software one included.
    pub fn new(hardware_only: bool) -> Result<Self> {
        let inst = instance();
        let mut all = pollster::block_on(inst.enumerate_adapters(wgpu::Backends::all()));
        let rank = |a: &wgpu::Adapter| {
            let i = a.get_info();
            let hw = match i.device_type {
                wgpu::DeviceType::DiscreteGpu => 0,
                wgpu::DeviceType::IntegratedGpu => 1,
                wgpu::DeviceType::VirtualGpu => 2,
                _ => 3,
            };
            // Prefer Vulkan (and the like) over GL for compute.
            (hw, i.backend == wgpu::Backend::Gl)
        };
        all.sort_by_key(rank);
        let adapter = all
            .into_iter()
            .find(|a| !hardware_only || rank(a).0 < 3)
            .ok_or_else(|| Error::Device(if hardware_only {
                "no hardware GPU adapter was found".into()
            } else {
                "--device gpu found no usable GPU adapter (on a machine without a GPU, install Mesa's software Vulkan driver, mesa-vulkan-drivers); use --device cpu".into()
            }))?;
        let info = adapter.get_info();
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("iterdiayn-gpu"),
            // Timestamps, where the adapter writes them, let `bench --kernels` time each kernel.
            required_features: adapter.features() & wgpu::Features::TIMESTAMP_QUERY,
            required_limits: adapter.limits(),
            ..Default::default()
        }))
        .map_err(|e| Error::Device(format!("the GPU adapter {} refused a device: {e}", info.name)))?;
        Ok(Self { device, queue, info })
    }
}

/// The GPU device running the kernels.
pub struct GpuBackend {
    ctx: Arc<GpuContext>,
    kernels: Mutex<QuickMap<(&'static str, &'static str), Arc<Kernel>>>,
    /// Each kernel file's module and the bindings each of its entry points uses.
    modules: Mutex<HashMap<&'static str, Module>>,
    /// Bind group and pipeline layouts by the bindings they hold (bit i: binding i).
    layouts: Mutex<HashMap<u8, (wgpu::BindGroupLayout, wgpu::PipelineLayout)>>,
    recorder: Mutex<Recorder>,
    /// Every dispatch's [`Params`] of one submission, one slot each, bound at a dynamic offset.
    arena: wgpu::Buffer,
    /// The slot stride of `arena`: the size of [`Params`] rounded up to the device's uniform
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
}

/// A map for the lookups every dispatch makes (kernels, bind groups, pooled buffers), hashed by
/// [`Quick`] rather than SipHash: their keys are few, small and the program's own.
type QuickMap<K, V> = HashMap<K, V, std::hash::BuildHasherDefault<Quick>>;

/// A multiply-rotate hasher of whole words (the scheme of rustc's FxHasher).
#[derive(Default)]
struct Quick(u64);

impl std::hash::Hasher for Quick {
    fn finish(&self) -> u64 {
        self.0
    }

    fn write(&mut self, bytes: &[u8]) {
        for word in bytes.chunks(8) {
            let mut w = [0u8; 8];
            w[..word.len()].copy_from_slice(word);
            self.write_u64(u64::from_le_bytes(w));
        }
    }

    fn write_u64(&mut self, word: u64) {
        self.0 = (self.0.rotate_left(5) ^ word).wrapping_mul(0x517c_c1b7_2722_0a95);
    }

    fn write_u8(&mut self, v: u8) {
        self.write_u64(v.into());
    }

    fn write_u32(&mut self, v: u32) {
        self.write_u64(v.into());
    }

    fn write_usize(&mut self, v: usize) {
        self.write_u64(v as u64);
    }
}

/// A compiled kernel file and the bindings each of its entry points uses.
type Module = (Arc<wgpu::ShaderModule>, HashMap<String, u8>);

/// A compute pipeline and the bindings its entry point uses (bit i: `@binding(i)`). Its layout
/// holds those alone, so a dispatch binds, and wgpu tracks, only the buffers the kernel touches.
struct Kernel {
    pipeline: wgpu::ComputePipeline,
    bind_layout: wgpu::BindGroupLayout,
    uses: u8,
}

/// The bindings of group 0 that each entry point of WGSL module `src` uses, as masks (bit i:
/// `@binding(i)`), from naga's analysis of which globals each entry point reaches.
pub fn entry_bindings(src: &str) -> std::result::Result<HashMap<String, u8>, String> {
    use naga::valid::{Capabilities, ValidationFlags, Validator};
    let module = naga::front::wgsl::parse_str(src).map_err(|e| e.emit_to_string(src))?;
    let info = Validator::new(ValidationFlags::all(), Capabilities::all())
        .validate(&module)
        .map_err(|e| e.emit_to_string(src))?;
    Ok(module
        .entry_points
        .iter()
        .enumerate()
        .map(|(i, entry)| {
            let reached = info.get_entry_point(i);
            let uses = module
                .global_variables
                .iter()
                .filter(|(handle, _)| !reached[*handle].is_empty())
                .filter_map(|(_, global)| global.binding.as_ref())
                .filter(|b| b.group == 0 && b.binding < 8)
                .fold(0u8, |mask, b| mask | 1 << b.binding);
            (entry.name.clone(), uses)
        })
        .collect())
}

/// The work recorded since the last submission: the encoder, the compute pass that consecutive
/// dispatches share (ended before any copy and before submitting), and the dispatches'
/// parameter slots, written to the arena just before the submission. (Field order matters:
/// the pass ends before its encoder is dropped.)
#[derive(Default)]
struct Recorder {
    pass: Option<wgpu::ComputePass<'static>>,
    encoder: Option<wgpu::CommandEncoder>,
    params: Vec<u8>,
    timing: Option<Timing>,
}

/// Timing of every dispatch on the device (`bench --kernels`): while on, each dispatch runs in a
/// compute pass of its own that writes a timestamp as it begins and ends, and each submission
/// waits for its timestamps and adds them up per kernel and workgroup grid.
struct Timing {
    queries: wgpu::QuerySet,
    resolved: wgpu::Buffer,
    readback: wgpu::Buffer,
    /// The kernel and grid of each dispatch recorded since the last submission.
    pending: Vec<(&'static str, [u32; 3])>,
    /// Calls and seconds per kernel and grid.
    totals: HashMap<(&'static str, [u32; 3]), (usize, f64)>,
}

/// The time one kernel took on the device over the dispatches timed, for one workgroup grid.
#[derive(Debug, Clone, PartialEq)]
pub struct KernelTime {
    /// The kernel's entry point.
    pub kernel: &'static str,
    /// Its workgroups in x, y and z.
    pub groups: [u32; 3],
    /// Dispatches timed.
    pub calls: usize,
    /// Their seconds on the device, from the first timestamp of each to the second.
    pub seconds: f64,
}

/// The command encoder of `slot`, begun if there is none.
fn encoder<'r>(device: &wgpu::Device, slot: &'r mut Option<wgpu::CommandEncoder>) -> &'r mut wgpu::CommandEncoder {
    slot.get_or_insert_with(|| {
        device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("iteration") })
    })
}

/// Parameter slots per submission; a longer run of dispatches submits early.
const ARENA_SLOTS: usize = 2048;

/// Cached bind groups beyond this many are dropped (shapes seen once, such as evaluation's).
const MAX_BIND_GROUPS: usize = 4096;

const WG: u32 = 256;
const PARAMS_BYTES: u64 = std::mem::size_of::<Params>() as u64;
const MAX_GROUPS: u32 = 65535;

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
            ctx,
        }
    }

    /// This backend with `product` computing every matrix product (for tuning and tests).
    pub fn with_product(self, product: GpuProduct) -> Self {
        Self { product, ..self }
    }

    /// The adapter's description.
    pub fn info(&self) -> &wgpu::AdapterInfo {
        &self.ctx.info
    }

    /// The bind group and pipeline layouts holding the bindings in `uses` (bit i: binding i):
    /// the parameter slot at 0 (a dynamic offset into the arena), inputs at 1–4, outputs at 5–7.
    fn layout(&self, uses: u8) -> (wgpu::BindGroupLayout, wgpu::PipelineLayout) {
        let mut layouts = self.layouts.lock().expect("layouts");
        let made = layouts.entry(uses).or_insert_with(|| {
            let ty = |binding: u32| match binding {
                0 => wgpu::BindingType::Buffer {
                    ty: wgpu::BufferBindingType::Uniform,
                    has_dynamic_offset: true,
                    min_binding_size: wgpu::BufferSize::new(PARAMS_BYTES),
                },
                _ => wgpu::BindingType::Buffer {
                    ty: wgpu::BufferBindingType::Storage { read_only: binding <= 4 },
                    has_dynamic_offset: false,
                    min_binding_size: None,
                },
            };
            let entries: Vec<_> = (0..8)
                .filter(|b| uses & 1 << b != 0)
                .map(|binding| wgpu::BindGroupLayoutEntry {
                    binding,
                    visibility: wgpu::ShaderStages::COMPUTE,
                    ty: ty(binding),
                    count: None,
                })
                .collect();
            let d = &self.ctx.device;
            let bind = d.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
                label: Some("kernel"),
                entries: &entries,
            });
            let pipeline = d.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
                label: Some("kernel"),
                bind_group_layouts: &[Some(&bind)],
                immediate_size: 0,
            });
            (bind, pipeline)
        });
        made.clone()
    }

    fn kernel(&self, file: &'static str, entry: &'static str) -> Arc<Kernel> {
        if let Some(k) = self.kernels.lock().expect("kernels").get(&(file, entry)) {
            return k.clone();
        }
        let (module, uses) = self
            .modules
            .lock()
            .expect("modules")
            .entry(file)
            .or_insert_with(|| {
                let src = shader_source(file).expect("a known kernel file");
                let uses = entry_bindings(&src).unwrap_or_else(|e| panic!("{file}.wgsl does not validate: {e}"));
                let module = self.ctx.device.create_shader_module(wgpu::ShaderModuleDescriptor {
                    label: Some(file),
                    source: wgpu::ShaderSource::Wgsl(src.into()),
                });
                (Arc::new(module), uses)
            })
            .clone();
        let uses = *uses.get(entry).unwrap_or_else(|| panic!("{file}.wgsl has no entry point {entry}"));
        let (bind_layout, layout) = self.layout(uses);
        let pipeline = self.ctx.device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some(entry),
            layout: Some(&layout),
            module: &module,
            entry_point: Some(entry),
            compilation_options: Default::default(),
            cache: None,
        });
        let k = Arc::new(Kernel { pipeline, bind_layout, uses });
        self.kernels.lock().expect("kernels").insert((file, entry), k.clone());
        k
    }

    fn buffer(&self, len: usize) -> wgpu::Buffer {
        self.ctx.device.create_buffer(&wgpu::BufferDescriptor {
            label: None,
            size: (len.max(4) * 4) as u64,
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        })
    }

    /// A buffer of `len` numbers for operations' outputs or an upload, reused from the pool
    /// when one of its size is free. Its old contents remain: every kernel writes all of its
    /// outputs. A buffer freed while recorded work still reads it is safe to reuse, because work
    /// runs in recording order.
    fn pooled(&self, len: usize) -> Arc<wgpu::Buffer> {
        let mut pool = self.pool.lock().expect("pool");
        let same_size = pool.entry((len.max(4) * 4) as u64).or_default();
        match same_size.iter().find(|b| Arc::strong_count(b) == 1) {
            Some(free) => free.clone(),
            None => {
                let fresh = Arc::new(self.buffer(len));
                same_size.push(fresh.clone());
                fresh
            }
        }
    }

    /// A pooled tensor for an operation's output or an upload.
    fn tensor(&self, shape: Shape) -> GpuTensor {
        GpuTensor { buf: self.pooled(shape.iter().product()), offset: 0, shape }
    }

    /// Where each member of a group of `shapes` starts, in bytes (at the device's storage
    /// binding alignment), and the numbers the group spans.
    fn group_layout(&self, shapes: impl IntoIterator<Item = Shape>) -> (Vec<u64>, usize) {
        let align = self.storage_align;
        let mut end = 0u64;
        let offsets = shapes
            .into_iter()
            .map(|shape| {
                let start = end.next_multiple_of(align);
                end = start + (shape.iter().product::<usize>() * 4) as u64;
                start
            })
            .collect();
        (offsets, end as usize / 4)
    }

    /// Members of `shapes` in `buf` at `offsets`.
    fn members(buf: &Arc<wgpu::Buffer>, offsets: &[u64], shapes: impl IntoIterator<Item = Shape>) -> Vec<GpuTensor> {
        offsets.iter().zip(shapes).map(|(&offset, shape)| GpuTensor { buf: buf.clone(), offset, shape }).collect()
    }

    /// The whole of the buffer `group` is stored in, as one flat tensor, when `group` is a
    /// group (every member in one buffer at the layout's offsets); else `None`.
    fn as_one(&self, group: &[GpuTensor]) -> Option<GpuTensor> {
        let first = group.first()?;
        let (offsets, len) = self.group_layout(group.iter().map(|t| t.shape));
        let stored_together =
            group.iter().zip(&offsets).all(|(t, &o)| Arc::ptr_eq(&t.buf, &first.buf) && t.offset == o);
        (stored_together && (len * 4) as u64 <= first.buf.size()).then(|| GpuTensor {
            buf: first.buf.clone(),
            offset: 0,
            shape: [1, 1, len],
        })
    }

    /// One elementwise dispatch of `entry` over whole groups when every operand is one (the
    /// padding between members included, which nothing else reads), else one per member.
    fn over_groups(&self, entry: &'static str, params: Params, ins: &[&[GpuTensor]], outs: &mut [&mut [GpuTensor]]) {
        let whole: Option<Vec<GpuTensor>> =
            ins.iter().copied().chain(outs.iter().map(|g| &**g)).map(|g| self.as_one(g)).collect();
        let whole = whole.filter(|w| w.iter().all(|t| t.shape == w[0].shape));
        let each: Vec<Vec<GpuTensor>> = match whole {
            Some(whole) => vec![whole],
            None => {
                let n = outs[0].len();
                (0..n)
                    .map(|i| ins.iter().map(|g| g[i].clone()).chain(outs.iter().map(|g| g[i].clone())).collect())
                    .collect()
            }
        };
        for operands in each {
            let n = operands[0].len();
            let (i, o) = operands.split_at(ins.len());
            let (i, o): (Vec<_>, Vec<_>) = (i.iter().collect(), o.iter().collect());
            self.elementwise("optim", entry, n, Params { rows: n as u32, ..params }, &i, &o);
        }
    }

    /// Write `data` into `dst` from its number `from` on. Work recorded so far may still read the
    /// old contents (of a pooled buffer, say), so it is submitted first: a queued write lands
    /// before the next submission, after earlier ones.
    fn write(&self, dst: &GpuTensor, from: usize, data: &[f32]) {
        self.flush();
        self.ctx.queue.write_buffer(&dst.buf, dst.offset + (from * 4) as u64, bytemuck::cast_slice(data));
    }

    /// Run `f`, which records `commands` copies, on the encoder, the shared compute pass ended
    /// first.
    fn with_encoder<R>(&self, commands: usize, f: impl FnOnce(&mut wgpu::CommandEncoder) -> R) -> R {
        self.recorded.fetch_add(commands, Ordering::Relaxed);
        let mut rec = self.recorder.lock().expect("recorder");
        rec.pass = None;
        f(encoder(&self.ctx.device, &mut rec.encoder))
    }

    /// Time every dispatch from now on (see [`GpuBackend::kernel_times`]); an error when the
    /// adapter cannot write timestamps.
    pub fn time_kernels(&self) -> Result<()> {
        let d = &self.ctx.device;
        if !d.features().contains(wgpu::Features::TIMESTAMP_QUERY) {
            return Err(Error::Device(format!(
                "the GPU adapter {} cannot write timestamps, so its kernels cannot be timed",
                self.ctx.info.name
            )));
        }
        let queries = 2 * ARENA_SLOTS as u32;
        let bytes = queries as u64 * 8;
        let buffer = |label, usage| {
            d.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size: bytes,
                usage,
                mapped_at_creation: false,
            })
        };
        let timing = Timing {
            queries: d.create_query_set(&wgpu::QuerySetDescriptor {
                label: Some("kernel times"),
                ty: wgpu::QueryType::Timestamp,
                count: queries,
            }),
            resolved: buffer("timestamps", wgpu::BufferUsages::QUERY_RESOLVE | wgpu::BufferUsages::COPY_SRC),
            readback: buffer("timestamps read back", wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST),
            pending: Vec::new(),
            totals: HashMap::new(),
        };
        let mut rec = self.recorder.lock().expect("recorder");
        // Work recorded untimed goes first.
        self.submit_recorded(&mut rec);
        rec.timing = Some(timing);
        Ok(())
    }

    /// The dispatches timed since [`GpuBackend::time_kernels`], by kernel and grid, the
    /// longest in total first; timing stops.
    pub fn kernel_times(&self) -> Vec<KernelTime> {
        let mut rec = self.recorder.lock().expect("recorder");
        self.submit_recorded(&mut rec);
        let Some(timing) = rec.timing.take() else { return Vec::new() };
        let mut times: Vec<KernelTime> = timing
            .totals
            .into_iter()
            .map(|((kernel, groups), (calls, seconds))| KernelTime { kernel, groups, calls, seconds })
            .collect();
        times
            .sort_by(|a, b| b.seconds.total_cmp(&a.seconds).then(a.kernel.cmp(b.kernel)).then(a.groups.cmp(&b.groups)));
        times
    }

    /// Submit what has been recorded.
    pub fn flush(&self) {
        let mut rec = self.recorder.lock().expect("recorder");
        self.submit_recorded(&mut rec);
    }

    /// Encode the work recorded since the last submission into a command buffer, as a
    /// submission would, and drop it unrun: benchmarks of the host's recording cost use this.
    pub fn discard(&self) {
        let mut rec = self.recorder.lock().expect("recorder");
        drop(Self::finish_recorded(&mut rec));
        rec.params.clear();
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

    /// The recorded work as a command buffer, the shared pass ended first; the parameter slots
    /// are left to the caller, and timed dispatches are forgotten.
    fn finish_recorded(rec: &mut Recorder) -> Option<wgpu::CommandBuffer> {
        rec.pass = None;
        if let Some(timing) = &mut rec.timing {
            timing.pending.clear();
        }
        rec.encoder.take().map(wgpu::CommandEncoder::finish)
    }

    fn submit_recorded(&self, rec: &mut Recorder) {
        // Timed dispatches: their timestamps resolved and copied out at the end of the work.
        let timed = rec.timing.as_ref().map_or(0, |t| t.pending.len());
        let pending = match (&mut rec.timing, timed) {
            (Some(t), 1..) => {
                rec.pass = None;
                let enc = encoder(&self.ctx.device, &mut rec.encoder);
                enc.resolve_query_set(&t.queries, 0..2 * timed as u32, &t.resolved, 0);
                enc.copy_buffer_to_buffer(&t.resolved, 0, &t.readback, 0, 16 * timed as u64);
                std::mem::take(&mut t.pending)
            }
            _ => Vec::new(),
        };
        let commands = Self::finish_recorded(rec);
        if !rec.params.is_empty() {
            // Queued writes land before the submission that follows, after earlier ones.
            self.ctx.queue.write_buffer(&self.arena, 0, &rec.params);
            rec.params.clear();
        }
        if let Some(commands) = commands {
            self.ctx.queue.submit([commands]);
            self.submissions.fetch_add(1, Ordering::Relaxed);
        }
        if let (Some(t), false) = (&mut rec.timing, pending.is_empty()) {
            let bytes = 16 * pending.len() as u64;
            t.readback.map_async(wgpu::MapMode::Read, ..bytes, |r| r.expect("the timestamp buffer maps"));
            self.ctx.device.poll(wgpu::PollType::wait_indefinitely()).expect("the device finishes its work");
            let view = t.readback.get_mapped_range(..bytes).expect("mapped");
            let ticks: &[u64] = bytemuck::cast_slice(&view);
            let tick_seconds = self.ctx.queue.get_timestamp_period() as f64 * 1e-9;
            for (key, pair) in pending.into_iter().zip(ticks.chunks_exact(2)) {
                let total = t.totals.entry(key).or_default();
                total.0 += 1;
                total.1 += pair[1].saturating_sub(pair[0]) as f64 * tick_seconds;
            }
            drop(view);
            t.readback.unmap();
        }
    }

    /// The bind group of `kernel`'s bindings: the arena at binding 0 and those of these storage
    /// buffer ranges (for bindings 1–7) that the kernel uses; made once.
    fn bind_group(&self, kernel: &Kernel, buffers: [Binding; 7]) -> wgpu::BindGroup {
        let mut cache = self.bind_groups.lock().expect("bind groups");
        let key = (kernel.uses, buffers);
        if let Some(bg) = cache.get(&key) {
            return bg.clone();
        }
        if cache.len() >= MAX_BIND_GROUPS {
            cache.clear();
        }
        let uniform = wgpu::BufferBinding { buffer: &self.arena, offset: 0, size: wgpu::BufferSize::new(PARAMS_BYTES) };
        let storage = key.1.iter().map(|(buffer, offset, size)| {
            wgpu::BindingResource::Buffer(wgpu::BufferBinding {
                buffer,
                offset: *offset,
                size: wgpu::BufferSize::new(*size),
            })
        });
        let entries: Vec<_> = std::iter::once(wgpu::BindingResource::Buffer(uniform))
            .chain(storage)
            .enumerate()
            .filter(|(b, _)| kernel.uses & 1 << b != 0)
            .map(|(binding, resource)| wgpu::BindGroupEntry { binding: binding as u32, resource })
            .collect();
        let bg = self.ctx.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: None,
            layout: &kernel.bind_layout,
            entries: &entries,
        });
        cache.insert(key, bg.clone());
        bg
    }

    /// Record one dispatch of `file::entry` with `ins` at bindings 1–4 and `outs` at 5–7.
    fn run(
        &self,
        file: &'static str,
        entry: &'static str,
        params: Params,
        ins: &[&GpuTensor],
        outs: &[&GpuTensor],
        groups: [u32; 3],
    ) {
        let kernel = self.kernel(file, entry);
        let unused = |b: &wgpu::Buffer| (b.clone(), 0, b.size());
        let buffers = std::array::from_fn(|slot| match slot {
            0..4 => ins.get(slot).map_or_else(|| unused(&self.dummy_in), |t| t.binding()),
            _ => outs.get(slot - 4).map_or_else(|| unused(&self.dummy_out[slot - 4]), |t| t.binding()),
        });
        let bind = self.bind_group(&kernel, buffers);
        let mut rec = self.recorder.lock().expect("recorder");
        if rec.params.len() == ARENA_SLOTS * self.slot {
            self.submit_recorded(&mut rec);
        }
        let offset = rec.params.len();
        rec.params.extend_from_slice(bytemuck::bytes_of(&params));
        rec.params.resize(offset + self.slot, 0);
        let Recorder { pass, encoder: slot, timing, .. } = &mut *rec;
        // A timed dispatch gets a pass of its own, with a timestamp at either end.
        let timed = timing.as_mut().map(|t| {
            t.pending.push((entry, groups));
            let at = 2 * (t.pending.len() as u32 - 1);
            wgpu::ComputePassTimestampWrites {
                query_set: &t.queries,
                beginning_of_pass_write_index: Some(at),
                end_of_pass_write_index: Some(at + 1),
            }
        });
        if pass.is_none() || timed.is_some() {
            // The open pass ends before the next begins on the same encoder.
            *pass = None;
            let desc = wgpu::ComputePassDescriptor { label: Some("kernels"), timestamp_writes: timed };
            *pass = Some(encoder(&self.ctx.device, slot).begin_compute_pass(&desc).forget_lifetime());
        }
        self.recorded.fetch_add(1, Ordering::Relaxed);
        self.bound.fetch_add((kernel.uses >> 1).count_ones() as usize, Ordering::Relaxed);
        let pass = rec.pass.as_mut().expect("a pass is open");
        pass.set_pipeline(&kernel.pipeline);
        let slot = offset as u32;
        pass.set_bind_group(0, &bind, if kernel.uses & 1 != 0 { std::slice::from_ref(&slot) } else { &[] });
        pass.dispatch_workgroups(groups[0], groups[1], groups[2]);
    }

    /// Workgroups for `n` invocations of a 1-D kernel, tiled over y beyond 65535 in x.
    fn groups_1d(n: usize) -> [u32; 3] {
        let g = (n as u32).div_ceil(WG).max(1);
        if g <= MAX_GROUPS {
            [g, 1, 1]
        } else {
            [MAX_GROUPS, g.div_ceil(MAX_GROUPS), 1]
        }
    }

    fn check(cond: bool, what: &str) {
        assert!(cond, "shape mismatch: {what}");
    }

    /// `out = a·b` through `strides` (a's row and column, b's row and column), with the bias
    /// added and ReLU applied when given, and with a or b read as zero where `mask` (laid out as
    /// that operand) is not positive; `col_sums`, when given, gets b's column sums as read
    /// (`[P, 1, cols]`). A `b` of fewer runs than `out` (and its bias) repeats over out's runs.
    #[allow(clippy::too_many_arguments)]
    fn matmul(
        &self,
        out: &GpuTensor,
        col_sums: Option<&GpuTensor>,
        a: &GpuTensor,
        b: &GpuTensor,
        bias: Option<&GpuTensor>,
        strides: [u32; 4],
        k: usize,
        relu: bool,
        mask: Mask<'_>,
    ) {
        let [p, rows, cols] = out.shape;
        let b_runs = b.shape[0];
        Self::check(p.is_multiple_of(b_runs), "matmul runs");
        let params = Params {
            g: if b_runs < p { b_runs as u32 } else { 0 },
            p: p as u32,
            rows: rows as u32,
            cols: cols as u32,
            k: k as u32,
            a: strides[0],
            b: strides[1],
            c: strides[2],
            d: strides[3],
            f0: if bias.is_some() { 1.0 } else { 0.0 },
            f1: if relu { 1.0 } else { 0.0 },
            f2: if matches!(mask, Mask::A(_)) { 1.0 } else { 0.0 },
            f3: if matches!(mask, Mask::B(_)) { 1.0 } else { 0.0 },
            e: col_sums.is_some() as u32,
            ..Params::default()
        };
        let mut ins = vec![a, b];
        match (bias, mask) {
            (None, Mask::None) => {}
            (Some(bias), Mask::None) => ins.push(bias),
            (bias, Mask::A(y) | Mask::B(y)) => ins.extend([bias.unwrap_or(y), y]),
        }
        // Large outputs take the register-tiled kernel; thin ones (heads, first-layer input
        // gradients) would leave most of its 64×64 tile idle.
        let tiled = match self.product {
            GpuProduct::Auto => rows >= 64 && cols >= 64,
            GpuProduct::Tiled => true,
            GpuProduct::Small => false,
        };
        let (entry, tile) = if tiled { ("matmul_tiled", 64) } else { ("matmul", 16) };
        self.run(
            "linear",
            entry,
            params,
            &ins,
            &[Some(out), col_sums].into_iter().flatten().collect::<Vec<_>>(),
            [(cols as u32).div_ceil(tile), (rows as u32).div_ceil(tile), p as u32],
        );
    }

    fn elementwise(
        &self,
        file: &'static str,
        entry: &'static str,
        n: usize,
        params: Params,
        ins: &[&GpuTensor],
        outs: &[&GpuTensor],
    ) {
        self.run(file, entry, params, ins, outs, Self::groups_1d(n));
    }

    fn random(&self, entry: &'static str, key: RngKey, offset: u64, n: usize, upper: u32, out: &GpuTensor) {
        self.elementwise("random", entry, n, Self::random_params(key, offset, n, upper), &[], &[out]);
    }

    /// The parameters of `random.wgsl`: `key`'s seed and stream, the position `offset`, `n`
    /// numbers and the bound `upper` of indices.
    fn random_params(key: RngKey, offset: u64, n: usize, upper: u32) -> Params {
        Params {
            rows: n as u32,
            cols: upper,
            a: key.seed as u32,
            b: (key.seed >> 32) as u32,
            c: key.stream as u32,
            d: offset as u32,
            k: (offset >> 32) as u32,
            ..Params::default()
        }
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
        let shapes = || parts.iter().map(|(_, shape)| *shape);
        for (data, shape) in parts {
            Self::check(data.len() == shape.iter().product::<usize>(), "upload_group data length");
        }
        let (offsets, len) = self.group_layout(shapes());
        let mut flat = vec![0.0; len];
        for ((data, _), &o) in parts.iter().zip(&offsets) {
            flat[o as usize / 4..][..data.len()].copy_from_slice(data);
        }
        let buf = Arc::new(self.buffer(len));
        self.ctx.queue.write_buffer(&buf, 0, bytemuck::cast_slice(&flat));
        Self::members(&buf, &offsets, shapes())
    }

    fn zeros_group(&self, shapes: &[Shape]) -> Vec<GpuTensor> {
        let (offsets, len) = self.group_layout(shapes.iter().copied());
        // Fresh buffers start zeroed.
        Self::members(&Arc::new(self.buffer(len)), &offsets, shapes.iter().copied())
    }

    fn duplicate_group(&self, group: &[GpuTensor]) -> Vec<GpuTensor> {
        let Some(whole) = self.as_one(group) else {
            return group.iter().map(|t| self.duplicate(t)).collect();
        };
        let copy = self.zeros_group(&group.iter().map(|t| t.shape).collect::<Vec<_>>());
        self.with_encoder(1, |enc| enc.copy_buffer_to_buffer(&whole.buf, 0, &copy[0].buf, 0, whole.bytes()));
        copy
    }

    fn output_group(&self, shapes: &[Shape]) -> Vec<GpuTensor> {
        let (offsets, len) = self.group_layout(shapes.iter().copied());
        Self::members(&self.pooled(len), &offsets, shapes.iter().copied())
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
        let size: u64 = ts.iter().map(|t| t.bytes()).sum();
        // A read-back buffer of this size from an earlier read, taken out while in use.
        let staging = self.staging.lock().expect("staging").remove(&size);
        let staging = staging.unwrap_or_else(|| {
            self.ctx.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("readback"),
                size: size.max(16),
                usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            })
        });
        self.with_encoder(ts.len(), |enc| {
            let mut at = 0;
            for t in ts {
                enc.copy_buffer_to_buffer(&t.buf, t.offset, &staging, at, t.bytes());
                at += t.bytes();
            }
        });
        self.flush();
        staging.map_async(wgpu::MapMode::Read, .., |r| r.expect("the readback buffer maps"));
        self.ctx.device.poll(wgpu::PollType::wait_indefinitely()).expect("the device finishes its work");
        self.waits.fetch_add(1, Ordering::Relaxed);
        let view = staging.get_mapped_range(..size.max(4)).expect("mapped");
        let all = bytemuck::cast_slice::<u8, f32>(&view);
        let mut at = 0;
        let out = ts
            .iter()
            .map(|t| {
                at += t.len();
                all[at - t.len()..at].to_vec()
            })
            .collect();
        drop(view);
        staging.unmap();
        self.staging.lock().expect("staging").insert(size, staging);
        out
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
        let (n, cols) = (idx.len(), src.shape[2]);
        let out = self.tensor([1, n, cols]);
        let params = Params { rows: n as u32, cols: cols as u32, ..Params::default() };
        self.elementwise("tensor", "gather", n * cols, params, &[src, idx], &[&out]);
        out
    }

    fn slice_cols(&self, t: &GpuTensor, start: usize, len: usize) -> GpuTensor {
        let [p, r, c] = t.shape;
        Self::check(start + len <= c, "slice_cols range");
        let out = self.tensor([p, r, len]);
        let params = Params {
            rows: (p * r) as u32,
            cols: len as u32,
            k: len as u32,
            a: 0,
            b: start as u32,
            c: c as u32,
            ..Params::default()
        };
        self.elementwise("tensor", "copy_cols", p * r * len, params, &[t], &[&out]);
        out
    }

    fn concat_cols(&self, parts: &[&GpuTensor]) -> GpuTensor {
        self.concat_cols_repeated(parts, 1)
    }

    fn concat_cols_repeated(&self, parts: &[&GpuTensor], times: usize) -> GpuTensor {
        let [p, r, _] = parts[0].shape;
        Self::check(parts.iter().all(|t| t.shape[0] == p && t.shape[1] == r), "concat_cols runs and rows");
        let total: usize = parts.iter().map(|t| t.shape[2]).sum();
        let out = self.tensor([p * times, r, total]);
        let mut offset = 0;
        // Four parts per dispatch, one per input binding.
        for group in parts.chunks(4) {
            let width = |i: usize| group.get(i).map_or(0, |t| t.shape[2] as u32);
            let params = Params {
                rows: (p * r) as u32,
                cols: total as u32,
                k: offset,
                a: width(0),
                b: width(1),
                c: width(2),
                d: width(3),
                e: times as u32,
                ..Params::default()
            };
            let n = (0..4).map(width).sum::<u32>();
            self.elementwise("tensor", "concat", p * r * n as usize, params, group, &[&out]);
            offset += n;
        }
        out
    }

    fn concat_one_hot(&self, stacks: &[&GpuTensor], z: &GpuTensor, width: usize) -> GpuTensor {
        let [p, r, c] = stacks[0].shape;
        Self::check(stacks.iter().all(|t| t.shape == [p, r, c]) && z.shape == [p, r, 1], "concat_one_hot operands");
        let out = self.tensor([p * stacks.len(), r, c + width]);
        // Three stacks per dispatch at in0–in2, the labels at in3.
        for (i, group) in stacks.chunks(3).enumerate() {
            let params = Params {
                rows: (p * r) as u32,
                cols: (c + width) as u32,
                a: c as u32,
                d: width as u32,
                e: group.len() as u32,
                k: (3 * i * p * r * (c + width)) as u32,
                ..Params::default()
            };
            let ins: Vec<&GpuTensor> = (0..3).map(|s| *group.get(s).unwrap_or(&group[0])).chain([z]).collect();
            self.elementwise("tensor", "stack_one_hot", group.len() * p * r * (c + width), params, &ins, &[&out]);
        }
        out
    }

    fn runs(&self, t: &GpuTensor, start: usize, count: usize) -> GpuTensor {
        let [p, r, c] = t.shape;
        Self::check(start + count <= p, "runs range");
        let offset = t.offset + (start * r * c * 4) as u64;
        if offset.is_multiple_of(self.storage_align) {
            // A view: the same storage, bound from its own offset.
            return GpuTensor { buf: t.buf.clone(), offset, shape: [count, r, c] };
        }
        let out = self.tensor([count, r, c]);
        self.with_encoder(1, |enc| enc.copy_buffer_to_buffer(&t.buf, offset, &out.buf, out.offset, out.bytes()));
        out
    }

    fn repeat_runs(&self, t: &GpuTensor, times: usize) -> GpuTensor {
        let [p, r, c] = t.shape;
        let out = self.tensor([p * times, r, c]);
        let size = t.bytes();
        self.with_encoder(times, |enc| {
            for i in 0..times as u64 {
                enc.copy_buffer_to_buffer(&t.buf, t.offset, &out.buf, i * size, size);
            }
        });
        out
    }

    fn sum_runs(&self, t: &GpuTensor, times: usize) -> GpuTensor {
        self.sum_runs_cols(t, times, 0, t.shape[2])
    }

    fn sum_runs_cols(&self, t: &GpuTensor, times: usize, start: usize, len: usize) -> GpuTensor {
        let [pt, r, c] = t.shape;
        Self::check(pt.is_multiple_of(times) && start + len <= c, "sum_runs groups and columns");
        let out = self.tensor([pt / times, r, len]);
        let n = out.len();
        let params = Params {
            rows: n as u32,
            cols: len as u32,
            k: times as u32,
            b: start as u32,
            c: c as u32,
            d: (pt / times * r * c) as u32,
            ..Params::default()
        };
        self.elementwise("tensor", "sum_groups", n, params, &[t], &[&out]);
        out
    }

    fn one_hot(&self, z: &GpuTensor, width: usize) -> GpuTensor {
        let [p, r, c] = z.shape;
        Self::check(c == 1, "one_hot labels are one column");
        let out = self.tensor([p, r, width]);
        let params = Params { rows: (p * r) as u32, cols: width as u32, ..Params::default() };
        self.elementwise("tensor", "one_hot", p * r * width, params, &[z], &[&out]);
        out
    }

    fn mean(&self, t: &GpuTensor) -> GpuTensor {
        let [p, r, c] = t.shape;
        let out = self.tensor([p, 1, 1]);
        let params = Params { rows: r as u32, cols: c as u32, ..Params::default() };
        self.run("tensor", "mean", params, &[t], &[&out], [1, 1, p as u32]);
        out
    }

    fn normal(&self, key: RngKey, offset: u64, shape: Shape) -> GpuTensor {
        let out = self.tensor(shape);
        // `cols` carries the numbers per run; run p's seed is key.seed + p.
        self.random("normal", key, offset, out.len(), (shape[1] * shape[2]) as u32, &out);
        out
    }

    fn normal_pair(&self, key: RngKey, offset: u64, shape: Shape) -> GpuTensor {
        let [p, r, c] = shape;
        let out = self.tensor([2 * p, r, c]);
        let n = p * r * c;
        let params = Params { e: 1, ..Self::random_params(key, offset, n, (r * c) as u32) };
        self.elementwise("random", "normal", 2 * n, params, &[], &[&out]);
        out
    }

    fn random_indices(&self, key: RngKey, offset: u64, upper: usize, count: usize) -> GpuTensor {
        let out = self.tensor([1, count, 1]);
        self.random("below", key, offset, count, upper as u32, &out);
        out
    }

    fn sample_rows(
        &self,
        blocks: &[&GpuTensor],
        key: RngKey,
        offset: u64,
        upper: usize,
        count: usize,
    ) -> Vec<GpuTensor> {
        let [p, capacity, _] = blocks[0].shape;
        Self::check(blocks.iter().all(|b| b.shape[..2] == [p, capacity]) && upper <= capacity, "sample_rows blocks");
        let outs: Vec<GpuTensor> = blocks.iter().map(|b| self.tensor([p, count, b.shape[2]])).collect();
        // Three blocks per dispatch, one per output binding; each draws the same indices.
        for (ins, outs) in blocks.chunks(3).zip(outs.chunks(3)) {
            let width = |i: usize| ins.get(i).map_or(0, |t| t.shape[2] as u32);
            let params = Params {
                e: width(0),
                f: width(1),
                g: width(2),
                p: p as u32,
                h: capacity as u32,
                ..Self::random_params(key, offset, count, upper as u32)
            };
            let n = p * count * (0..3).map(width).sum::<u32>() as usize;
            self.elementwise("random", "sample_rows", n, params, ins, &outs.iter().collect::<Vec<_>>());
        }
        outs
    }

    fn linear(&self, x: &GpuTensor, w: &GpuTensor, b: &GpuTensor, act: Activation) -> GpuTensor {
        let [p, rows, inp] = x.shape;
        let [pw, _, out] = w.shape;
        Self::check(p % pw == 0 && w.shape == [pw, inp, out] && b.shape == [pw, 1, out], "linear operands");
        let y = self.tensor([p, rows, out]);
        self.matmul(&y, None, x, w, Some(b), [inp as u32, 1, out as u32, 1], inp, act == Activation::Relu, Mask::None);
        y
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
        let [p, rows, inp] = x.shape;
        let out = w.shape[2];
        Self::check(y.shape == [p, rows, out] && dy.shape == y.shape, "linear_backward operands");
        // dz = dy where ReLU's output was positive, applied as each kernel reads dy.
        let relu = (act == Activation::Relu).then_some(y);
        let dx = want_dx.then(|| {
            // dx = dz · Wᵀ: W read as its transpose.
            let dx = self.tensor([p, rows, inp]);
            let mask = relu.map_or(Mask::None, Mask::A);
            self.matmul(&dx, None, dy, w, None, [out as u32, 1, 1, out as u32], out, false, mask);
            dx
        });
        if let Some(LinearGrads { weight: dw, bias: db }) = into {
            Self::check(dw.shape == w.shape && db.shape == [p, 1, out], "linear_backward gradients");
            // dW = xᵀ · dz, x read as its transpose, and db = Σ_rows dz in the same dispatch.
            let mask = relu.map_or(Mask::None, Mask::B);
            self.matmul(dw, Some(db), x, dy, None, [1, inp as u32, out as u32, 1], rows, false, mask);
        }
        dx
    }

    fn tanh_gaussian(&self, head: &GpuTensor, eps: &GpuTensor) -> (GpuTensor, GpuTensor) {
        let [p, rows, two_a] = head.shape;
        let a = two_a / 2;
        Self::check(eps.shape == [p, rows, a], "tanh_gaussian noise");
        let (action, logp) = (self.tensor([p, rows, a]), self.tensor([p, rows, 1]));
        let params = Params { rows: (p * rows) as u32, k: a as u32, ..Params::default() };
        self.elementwise("policy", "sample", p * rows, params, &[head, eps], &[&action, &logp]);
        (action, logp)
    }

    fn tanh_mean(&self, head: &GpuTensor) -> GpuTensor {
        let [p, rows, two_a] = head.shape;
        let a = two_a / 2;
        let out = self.tensor([p, rows, a]);
        let params = Params { rows: (p * rows) as u32, k: a as u32, ..Params::default() };
        self.elementwise("policy", "mean_action", p * rows * a, params, &[head], &[&out]);
        out
    }

    fn tanh_gaussian_backward(
        &self,
        head: &GpuTensor,
        eps: &GpuTensor,
        d_action: &GpuTensor,
        d_logp: &GpuTensor,
    ) -> GpuTensor {
        let [p, rows, two_a] = head.shape;
        let a = two_a / 2;
        Self::check(d_action.shape == [p, rows, a] && d_logp.shape == [p, rows, 1], "tanh_gaussian_backward");
        let out = self.tensor(head.shape);
        let params = Params { rows: (p * rows) as u32, k: a as u32, ..Params::default() };
        self.elementwise("policy", "sample_backward", p * rows, params, &[head, eps, d_action, d_logp], &[&out]);
        out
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
        let [p, rows, _] = reward.shape;
        Self::check(
            q_next.shape == [2 * p, rows, 1] && done.shape == reward.shape && log_alpha.shape == [p, 1, 1],
            "soft_target operands",
        );
        let out = self.tensor(reward.shape);
        let params = Params { p: p as u32, rows: rows as u32, f0: gamma, ..Params::default() };
        // log α rides in the second output slot, which the kernel only reads.
        let ins = [reward, done, q_next, logp_next];
        self.elementwise("tensor", "soft_target", p * rows, params, &ins, &[&out, log_alpha]);
        out
    }

    fn mse_twin(&self, q: &GpuTensor, target: &GpuTensor) -> (GpuTensor, GpuTensor) {
        let [pp, rows, _] = q.shape;
        let p = pp / 2;
        Self::check(target.shape == [p, rows, 1], "mse_twin target");
        let (loss, dq) = (self.tensor([p, 1, 1]), self.tensor(q.shape));
        let params = Params { p: p as u32, rows: rows as u32, ..Params::default() };
        self.run("tensor", "mse_twin", params, &[q, target], &[&loss, &dq], [1, 1, p as u32]);
        (loss, dq)
    }

    fn actor_loss(&self, logp: &GpuTensor, q: &GpuTensor, log_alpha: &GpuTensor) -> (GpuTensor, GpuTensor, GpuTensor) {
        let [p, rows, _] = logp.shape;
        Self::check(q.shape == [2 * p, rows, 1] && log_alpha.shape == [p, 1, 1], "actor_loss operands");
        let (loss, d_logp, d_q) = (self.tensor([p, 1, 1]), self.tensor(logp.shape), self.tensor(q.shape));
        let params = Params { p: p as u32, rows: rows as u32, ..Params::default() };
        self.run("tensor", "actor_loss", params, &[logp, q, log_alpha], &[&loss, &d_logp, &d_q], [1, 1, p as u32]);
        (loss, d_logp, d_q)
    }

    fn alpha_grad(&self, logp: &GpuTensor, target_entropy: f32) -> GpuTensor {
        let [p, r, c] = logp.shape;
        let out = self.tensor([p, 1, 1]);
        // The mean kernel negates mean + target itself.
        let params = Params { rows: r as u32, cols: c as u32, a: 1, f0: target_entropy, ..Params::default() };
        self.run("tensor", "mean", params, &[logp], &[&out], [1, 1, p as u32]);
        out
    }

    fn log_softmax_pick(
        &self,
        logits: &GpuTensor,
        z: &GpuTensor,
        skills: &GpuTensor,
        shifted: bool,
    ) -> (GpuTensor, GpuTensor) {
        let [p, rows, k] = logits.shape;
        Self::check(z.shape == [p, rows, 1] && skills.shape == [p, 1, 2], "log_softmax_pick operands");
        let (logq, hit) = (self.tensor([p, rows, 1]), self.tensor([p, rows, 1]));
        let params = Params { p: p as u32, rows: rows as u32, cols: k as u32, a: shifted as u32, ..Params::default() };
        self.elementwise("softmax", "pick", p * rows, params, &[logits, z, skills], &[&logq, &hit]);
        (logq, hit)
    }

    fn softmax_cross_entropy(&self, logits: &GpuTensor, z: &GpuTensor, skills: &GpuTensor) -> (GpuTensor, GpuTensor) {
        let [p, rows, k] = logits.shape;
        Self::check(z.shape == [p, rows, 1] && skills.shape == [p, 1, 2], "softmax_cross_entropy operands");
        let (d, loss) = (self.tensor(logits.shape), self.tensor([p, 1, 1]));
        let params = Params { p: p as u32, rows: rows as u32, cols: k as u32, ..Params::default() };
        // One workgroup per run, summing its rows' losses as it writes their gradients.
        self.run("softmax", "cross_entropy", params, &[logits, z, skills], &[&d, &loss], [1, 1, p as u32]);
        (loss, d)
    }

    fn add_scalar(&self, a: &GpuTensor, s: f32) -> GpuTensor {
        let out = self.tensor(a.shape);
        let n = a.len();
        self.elementwise("tensor", "map", n, Params { rows: n as u32, f0: s, ..Params::default() }, &[a], &[&out]);
        out
    }

    fn adam(
        &self,
        params: &mut [GpuTensor],
        grads: &[GpuTensor],
        m: &mut [GpuTensor],
        v: &mut [GpuTensor],
        s: AdamStep,
    ) {
        let same = |g: &[GpuTensor]| g.len() == params.len() && g.iter().zip(&*params).all(|(a, b)| a.shape == b.shape);
        Self::check(same(grads) && same(m) && same(v), "adam operands");
        let (c1, c2) = s.bias_corrections();
        let (c1, c2) = (c1 as f32, c2 as f32);
        let params_block = Params {
            a: c1.to_bits(),
            b: c2.to_bits(),
            f0: s.lr,
            f1: s.beta1,
            f2: s.beta2,
            f3: s.eps,
            ..Params::default()
        };
        self.over_groups("adam", params_block, &[grads], &mut [params, m, v]);
    }

    fn polyak(&self, targets: &mut [GpuTensor], sources: &[GpuTensor], tau: f32) {
        Self::check(
            targets.len() == sources.len() && targets.iter().zip(sources).all(|(t, s)| t.shape == s.shape),
            "polyak operands",
        );
        self.over_groups("polyak", Params { f0: tau, ..Params::default() }, &[sources], &mut [targets]);
    }
}
