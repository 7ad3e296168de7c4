//! Recording: dispatches into one compute pass of one command encoder, their parameter slots
//! in one arena, submitted when the host needs a number back.

use std::sync::atomic::Ordering;

use super::shaders::ParamBlock;
use super::{GpuBackend, GpuTensor, ARENA_SLOTS};

/// The work recorded since the last submission: the encoder, the compute pass that consecutive
/// dispatches share (ended before any copy and before submitting), and the dispatches'
/// parameter slots, written to the arena just before the submission. (Field order matters:
/// the pass ends before its encoder is dropped.)
#[derive(Default)]
pub(crate) struct Recorder {
    pub pass: Option<wgpu::ComputePass<'static>>,
    pub encoder: Option<wgpu::CommandEncoder>,
    pub params: Vec<u8>,
    pub timing: Option<super::profiler::Timing>,
}

/// The command encoder of `slot`, begun if there is none.
pub(crate) fn encoder<'r>(
    device: &wgpu::Device,
    slot: &'r mut Option<wgpu::CommandEncoder>,
) -> &'r mut wgpu::CommandEncoder {
    slot.get_or_insert_with(|| {
        device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("iteration") })
    })
}

impl GpuBackend {
    /// Record one dispatch of `file::entry` with its parameter block `params` at binding 0,
    /// `ins` at bindings 1–4 and `outs` at 5–7.
    pub(crate) fn run<P: ParamBlock>(
        &self,
        file: &'static str,
        entry: &'static str,
        params: P,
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

    /// [`GpuBackend::run`] of a 1-D kernel over `n` invocations.
    pub(crate) fn elementwise<P: ParamBlock>(
        &self,
        file: &'static str,
        entry: &'static str,
        n: usize,
        params: P,
        ins: &[&GpuTensor],
        outs: &[&GpuTensor],
    ) {
        self.run(file, entry, params, ins, outs, Self::groups_1d(n));
    }

    /// Run `f`, which records `commands` copies, on the encoder, the shared compute pass ended
    /// first.
    pub(crate) fn with_encoder<R>(&self, commands: usize, f: impl FnOnce(&mut wgpu::CommandEncoder) -> R) -> R {
        self.recorded.fetch_add(commands, Ordering::Relaxed);
        let mut rec = self.recorder.lock().expect("recorder");
        rec.pass = None;
        f(encoder(&self.ctx.device, &mut rec.encoder))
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

    /// The recorded work as a command buffer, the shared pass ended first; the parameter slots
    /// are left to the caller, and timed dispatches are forgotten.
    pub(crate) fn finish_recorded(rec: &mut Recorder) -> Option<wgpu::CommandBuffer> {
        rec.pass = None;
        if let Some(timing) = &mut rec.timing {
            timing.pending.clear();
        }
        rec.encoder.take().map(wgpu::CommandEncoder::finish)
    }

    pub(crate) fn submit_recorded(&self, rec: &mut Recorder) {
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
}
