//! Random numbers (`random.wgsl`): Philox normals and indices, and replay rows sampled with them.

use super::super::shaders::{param_block, ParamLayout};
use super::super::{GpuBackend, GpuTensor};
use crate::backend::RandomOps;
use crate::backend::Shape;
use crate::rng::{AxisKey, RngKey, RowDraw};

const FILE: &str = "random";

param_block!(
    /// `random.wgsl`'s kernels: `key`, the position of the first number, and what each kernel
    /// draws.
    DrawParams {
        /// Numbers (normal, below) or rows per run (sample_rows).
        count: u32,
        /// Numbers per run (normal; run r from the stream of seeds[r]).
        per_run: u32,
        /// Indices are drawn in [0, upper).
        upper: u32,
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
        /// sample_rows: 1 draws each batch's rows without replacement.
        distinct: u32,
    }
);

/// The parameter blocks of `random.wgsl`.
pub(crate) const LAYOUTS: &[ParamLayout] = &[ParamLayout::of::<DrawParams>(FILE)];

/// `count` numbers of `stream` from position `offset` on.
fn params_of(stream: crate::rng::Stream, offset: u64, count: usize) -> DrawParams {
    DrawParams {
        count: count as u32,
        stream: stream as u32,
        offset_lo: offset as u32,
        offset_hi: (offset >> 32) as u32,
        ..DrawParams::default()
    }
}

/// The inputs of a draw: up to three blocks at bindings 1–3 (the first standing in for those
/// missing, which a draw reads none of) and the seed table at binding 4.
fn inputs<'a>(blocks: &[&'a GpuTensor], seeds: &'a GpuTensor) -> [&'a GpuTensor; 4] {
    let block = |i: usize| blocks.get(i).or(blocks.first()).copied().unwrap_or(seeds);
    [block(0), block(1), block(2), seeds]
}

impl RandomOps for GpuBackend {
    fn normal(&self, key: &AxisKey, offset: u64, shape: Shape) -> GpuTensor {
        let out = self.tensor(shape);
        let seeds = self.seed_table(key.seeds.first_n(shape[0]));
        let params = DrawParams { per_run: (shape[1] * shape[2]) as u32, ..params_of(key.stream, offset, out.len()) };
        self.elementwise(FILE, "normal", out.len(), params, &inputs(&[], &seeds), &[&out]);
        out
    }

    fn normal_pair(&self, key: &AxisKey, offset: u64, shape: Shape) -> GpuTensor {
        let [p, r, c] = shape;
        let out = self.tensor([2 * p, r, c]);
        let n = p * r * c;
        let seeds = self.seed_table(key.seeds.first_n(p));
        let params = DrawParams { per_run: (r * c) as u32, pair: 1, ..params_of(key.stream, offset, n) };
        self.elementwise(FILE, "normal", 2 * n, params, &inputs(&[], &seeds), &[&out]);
        out
    }

    fn random_indices(&self, key: RngKey, offset: u64, upper: usize, count: usize) -> GpuTensor {
        let out = self.tensor([1, count, 1]);
        let seeds = self.seed_table(vec![key.seed]);
        let params = DrawParams { upper: upper as u32, ..params_of(key.stream, offset, count) };
        self.elementwise(FILE, "below", count, params, &inputs(&[], &seeds), &[&out]);
        out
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
        let [p, capacity, _] = blocks[0].shape;
        GpuBackend::check(
            blocks.iter().all(|b| b.shape[..2] == [p, capacity]) && upper <= capacity,
            "sample_rows blocks",
        );
        GpuBackend::check(
            draw == RowDraw::WithReplacement || count <= upper,
            "sample_rows: more distinct rows than there are",
        );
        let outs: Vec<GpuTensor> = blocks.iter().map(|b| self.tensor([p, count, b.shape[2]])).collect();
        let seeds = self.seed_table(key.seeds.first_n(p));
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
                distinct: (draw == RowDraw::WithoutReplacement) as u32,
                ..params_of(key.stream, offset, count)
            };
            let n = p * count * (0..3).map(width).sum::<u32>() as usize;
            self.elementwise(FILE, "sample_rows", n, params, &inputs(ins, &seeds), &outs.iter().collect::<Vec<_>>());
        }
        outs
    }
}
