//! Random numbers (`random.wgsl`): Philox normals and indices, and replay rows sampled with them.

use super::super::shaders::{param_block, ParamLayout};
use super::super::{GpuBackend, GpuTensor};
use crate::backend::Shape;
use crate::rng::RngKey;

const FILE: &str = "random";

param_block!(
    /// `random.wgsl`'s kernels: `key`, the position of the first number, and what each kernel
    /// draws.
    DrawParams {
        /// Numbers (normal, below) or rows per run (sample_rows).
        count: u32,
        /// Numbers per run (normal; run r from the stream of seed + r).
        per_run: u32,
        /// Indices are drawn in [0, upper).
        upper: u32,
        seed_lo: u32,
        seed_hi: u32,
        stream: u32,
        offset_lo: u32,
        offset_hi: u32,
        /// normal: 1 draws a second set after the first.
        pair: u32,
        /// sample_rows: runs, each run's rows, and the blocks' columns.
        runs: u32,
        capacity: u32,
        width0: u32,
        width1: u32,
        width2: u32,
    }
);

/// The parameter blocks of `random.wgsl`.
pub(crate) const LAYOUTS: &[ParamLayout] = &[ParamLayout::of::<DrawParams>(FILE)];

/// `count` numbers of `key`'s streams from position `offset` on.
fn draw(key: RngKey, offset: u64, count: usize) -> DrawParams {
    DrawParams {
        count: count as u32,
        seed_lo: key.seed as u32,
        seed_hi: (key.seed >> 32) as u32,
        stream: key.stream as u32,
        offset_lo: offset as u32,
        offset_hi: (offset >> 32) as u32,
        ..DrawParams::default()
    }
}

pub(crate) fn normal(be: &GpuBackend, key: RngKey, offset: u64, shape: Shape) -> GpuTensor {
    let out = be.tensor(shape);
    // Run p's seed is key.seed + p.
    let params = DrawParams { per_run: (shape[1] * shape[2]) as u32, ..draw(key, offset, out.len()) };
    be.elementwise(FILE, "normal", out.len(), params, &[], &[&out]);
    out
}

pub(crate) fn normal_pair(be: &GpuBackend, key: RngKey, offset: u64, shape: Shape) -> GpuTensor {
    let [p, r, c] = shape;
    let out = be.tensor([2 * p, r, c]);
    let n = p * r * c;
    let params = DrawParams { per_run: (r * c) as u32, pair: 1, ..draw(key, offset, n) };
    be.elementwise(FILE, "normal", 2 * n, params, &[], &[&out]);
    out
}

pub(crate) fn random_indices(be: &GpuBackend, key: RngKey, offset: u64, upper: usize, count: usize) -> GpuTensor {
    let out = be.tensor([1, count, 1]);
    let params = DrawParams { upper: upper as u32, ..draw(key, offset, count) };
    be.elementwise(FILE, "below", count, params, &[], &[&out]);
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
        let params = DrawParams {
            upper: upper as u32,
            runs: p as u32,
            capacity: capacity as u32,
            width0: width(0),
            width1: width(1),
            width2: width(2),
            ..draw(key, offset, count)
        };
        let n = p * count * (0..3).map(width).sum::<u32>() as usize;
        be.elementwise(FILE, "sample_rows", n, params, ins, &outs.iter().collect::<Vec<_>>());
    }
    outs
}
