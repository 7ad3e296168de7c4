//! Tensors made, filled and read back, alone or in groups stored in one buffer: uploads are
//! queued writes, read-backs copy into a staging buffer and wait for the device once.

use std::sync::atomic::Ordering;
use std::sync::Arc;

use super::{GpuBackend, GpuTensor};
use crate::backend::{MemoryOps, Shape, TensorOps};

impl MemoryOps for GpuBackend {
    type Tensor = GpuTensor;
    type Index = GpuTensor;

    fn zeros(&self, shape: Shape) -> GpuTensor {
        // wgpu zero-initialises new buffers (pooled ones hold old contents).
        GpuTensor { buf: Arc::new(self.buffer(shape.iter().product())), offset: 0, shape }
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

    fn upload_group(&self, parts: &[(&[f32], Shape)]) -> Vec<GpuTensor> {
        let shapes = || parts.iter().map(|(_, shape)| *shape);
        for (data, shape) in parts {
            GpuBackend::check(data.len() == shape.iter().product::<usize>(), "upload_group data length");
        }
        let (offsets, len) = self.group_layout(shapes());
        let mut flat = vec![0.0; len];
        for ((data, _), &o) in parts.iter().zip(&offsets) {
            flat[o as usize / 4..][..data.len()].copy_from_slice(data);
        }
        let buf = Arc::new(self.buffer(len));
        self.ctx.queue.write_buffer(&buf, 0, bytemuck::cast_slice(&flat));
        GpuBackend::members(&buf, &offsets, shapes())
    }

    fn zeros_group(&self, shapes: &[Shape]) -> Vec<GpuTensor> {
        let (offsets, len) = self.group_layout(shapes.iter().copied());
        // Fresh buffers start zeroed.
        GpuBackend::members(&Arc::new(self.buffer(len)), &offsets, shapes.iter().copied())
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
        GpuBackend::members(&self.pooled(len), &offsets, shapes.iter().copied())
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
}
