//! Random numbers (`random.wgsl`): Philox normals and indices, and replay rows sampled with them.

use super::super::shaders::Params;
use super::super::{GpuBackend, GpuTensor};
use crate::backend::Shape;
use crate::rng::RngKey;

impl GpuBackend {
    pub(crate) fn random(&self, entry: &'static str, key: RngKey, offset: u64, n: usize, upper: u32, out: &GpuTensor) {
        self.elementwise("random", entry, n, Self::random_params(key, offset, n, upper), &[], &[out]);
    }

    /// The parameters of `random.wgsl`: `key`'s seed and stream, the position `offset`, `n`
    /// numbers and the bound `upper` of indices.
    pub(crate) fn random_params(key: RngKey, offset: u64, n: usize, upper: u32) -> Params {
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

pub(crate) fn normal(be: &GpuBackend, key: RngKey, offset: u64, shape: Shape) -> GpuTensor {
    let out = be.tensor(shape);
    // `cols` carries the numbers per run; run p's seed is key.seed + p.
    be.random("normal", key, offset, out.len(), (shape[1] * shape[2]) as u32, &out);
    out
}

pub(crate) fn normal_pair(be: &GpuBackend, key: RngKey, offset: u64, shape: Shape) -> GpuTensor {
    let [p, r, c] = shape;
    let out = be.tensor([2 * p, r, c]);
    let n = p * r * c;
    let params = Params { e: 1, ..GpuBackend::random_params(key, offset, n, (r * c) as u32) };
    be.elementwise("random", "normal", 2 * n, params, &[], &[&out]);
    out
}

pub(crate) fn random_indices(be: &GpuBackend, key: RngKey, offset: u64, upper: usize, count: usize) -> GpuTensor {
    let out = be.tensor([1, count, 1]);
    be.random("below", key, offset, count, upper as u32, &out);
    out
}

pub(crate) fn sample_rows(
    be: &GpuBackend,
    blocks: &[&GpuTensor],
    key: RngKey,
    offset: u64,
    upper: usize,
    count: usize,
) -> Vec<GpuTensor> {
    let [p, capacity, _] = blocks[0].shape;
    GpuBackend::check(blocks.iter().all(|b| b.shape[..2] == [p, capacity]) && upper <= capacity, "sample_rows blocks");
    let outs: Vec<GpuTensor> = blocks.iter().map(|b| be.tensor([p, count, b.shape[2]])).collect();
    // Three blocks per dispatch, one per output binding; each draws the same indices.
    for (ins, outs) in blocks.chunks(3).zip(outs.chunks(3)) {
        let width = |i: usize| ins.get(i).map_or(0, |t| t.shape[2] as u32);
        let params = Params {
            e: width(0),
            f: width(1),
            g: width(2),
            p: p as u32,
            h: capacity as u32,
            ..GpuBackend::random_params(key, offset, count, upper as u32)
        };
        let n = p * count * (0..3).map(width).sum::<u32>() as usize;
        be.elementwise("random", "sample_rows", n, params, ins, &outs.iter().collect::<Vec<_>>());
    }
    outs
}
