//! Compiled kernels, their bind group and pipeline layouts, and the bind groups that recur in
//! every update, each made once and cached.

use std::collections::HashMap;
use std::sync::Arc;

use super::shaders::{entry_bindings, shader_source};
use super::{Binding, GpuBackend, MAX_BIND_GROUPS, PARAMS_BYTES};

/// A map for the lookups every dispatch makes (kernels, bind groups, pooled buffers), hashed by
/// [`Quick`] rather than SipHash: their keys are few, small and the program's own.
pub(crate) type QuickMap<K, V> = HashMap<K, V, std::hash::BuildHasherDefault<Quick>>;

/// A multiply-rotate hasher of whole words (the scheme of rustc's FxHasher).
#[derive(Default)]
pub(crate) struct Quick(u64);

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
pub(crate) type Module = (Arc<wgpu::ShaderModule>, HashMap<String, u8>);

/// A compute pipeline and the bindings its entry point uses (bit i: `@binding(i)`). Its layout
/// holds those alone, so a dispatch binds, and wgpu tracks, only the buffers the kernel touches.
pub(crate) struct Kernel {
    pub pipeline: wgpu::ComputePipeline,
    pub bind_layout: wgpu::BindGroupLayout,
    pub uses: u8,
}

impl GpuBackend {
    /// The bind group and pipeline layouts holding the bindings in `uses` (bit i: binding i):
    /// the parameter slot at 0 (a dynamic offset into the arena), inputs at 1–4, outputs at 5–7.
    pub(crate) fn layout(&self, uses: u8) -> (wgpu::BindGroupLayout, wgpu::PipelineLayout) {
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

    pub(crate) fn kernel(&self, file: &'static str, entry: &'static str) -> Arc<Kernel> {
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

    /// The bind group of `kernel`'s bindings: the arena at binding 0 and those of these storage
    /// buffer ranges (for bindings 1–7) that the kernel uses; made once.
    pub(crate) fn bind_group(&self, kernel: &Kernel, buffers: [Binding; 7]) -> wgpu::BindGroup {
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
}
