//! Device buffers pooled by size, the layout of groups of tensors stored in one buffer, and
//! writes.

use std::sync::Arc;

use super::{GpuBackend, GpuTensor};
use crate::backend::Shape;

impl GpuBackend {
    pub(crate) fn buffer(&self, len: usize) -> wgpu::Buffer {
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
    pub(crate) fn pooled(&self, len: usize) -> Arc<wgpu::Buffer> {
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
    pub(crate) fn tensor(&self, shape: Shape) -> GpuTensor {
        GpuTensor { buf: self.pooled(shape.iter().product()), offset: 0, shape }
    }

    /// Where each member of a group of `shapes` starts, in bytes (at the device's storage
    /// binding alignment), and the numbers the group spans.
    pub(crate) fn group_layout(&self, shapes: impl IntoIterator<Item = Shape>) -> (Vec<u64>, usize) {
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
    pub(crate) fn members(
        buf: &Arc<wgpu::Buffer>,
        offsets: &[u64],
        shapes: impl IntoIterator<Item = Shape>,
    ) -> Vec<GpuTensor> {
        offsets.iter().zip(shapes).map(|(&offset, shape)| GpuTensor { buf: buf.clone(), offset, shape }).collect()
    }

    /// The whole of the buffer `group` is stored in, as one flat tensor, when `group` is a
    /// group (every member in one buffer at the layout's offsets); else `None`.
    pub(crate) fn as_one(&self, group: &[GpuTensor]) -> Option<GpuTensor> {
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

    /// Write `data` into `dst` from its number `from` on. Work recorded so far may still read the
    /// old contents (of a pooled buffer, say), so it is submitted first: a queued write lands
    /// before the next submission, after earlier ones.
    pub(crate) fn write(&self, dst: &GpuTensor, from: usize, data: &[f32]) {
        self.flush();
        self.ctx.queue.write_buffer(&dst.buf, dst.offset + (from * 4) as u64, bytemuck::cast_slice(data));
    }
}
