//! Timing of every dispatch on the device (`bench --kernels`) with timestamp queries.

use std::collections::HashMap;

use super::{GpuBackend, ARENA_SLOTS};
use crate::error::{Error, Result};

/// Timing of every dispatch on the device (`bench --kernels`): while on, each dispatch runs in a
/// compute pass of its own that writes a timestamp as it begins and ends, and each submission
/// waits for its timestamps and adds them up per kernel and workgroup grid.
pub(crate) struct Timing {
    pub queries: wgpu::QuerySet,
    pub resolved: wgpu::Buffer,
    pub readback: wgpu::Buffer,
    /// The kernel and grid of each dispatch recorded since the last submission.
    pub pending: Vec<(&'static str, [u32; 3])>,
    /// Calls and seconds per kernel and grid.
    pub totals: HashMap<(&'static str, [u32; 3]), (usize, f64)>,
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

impl GpuBackend {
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
}
