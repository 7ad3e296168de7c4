//! Random numbers from the counter-based generator, and replay rows sampled with them.

use super::{check, CpuBackend, CpuTensor, Real};
use crate::backend::{RandomOps, Shape};
use crate::rng::{self, AxisKey, RngKey, RowDraw};

impl<F: Real> RandomOps for CpuBackend<F> {
    fn normal(&self, key: &AxisKey, offset: u64, shape: Shape) -> CpuTensor<F> {
        let per_run = shape[1] * shape[2];
        let mut numbers = vec![0.0; per_run];
        let mut data = Vec::with_capacity(shape[0] * per_run);
        for p in 0..shape[0] {
            rng::normals_into(key.run(p), offset, &mut numbers);
            data.extend(numbers.iter().map(|&x| F::of(x as f64)));
        }
        CpuTensor { data, shape }
    }

    fn normal_pair(&self, key: &AxisKey, offset: u64, shape: Shape) -> CpuTensor<F> {
        let per_run = (shape[1] * shape[2]) as u64;
        CpuTensor::stacked(&[self.normal(key, offset, shape), self.normal(key, offset + per_run, shape)])
    }

    fn random_indices(&self, key: RngKey, offset: u64, upper: usize, count: usize) -> Vec<usize> {
        (0..count as u64).map(|i| rng::below(key, offset + i, upper as u32) as usize).collect()
    }

    fn sample_rows(
        &self,
        blocks: &[&CpuTensor<F>],
        key: &AxisKey,
        offset: u64,
        upper: usize,
        count: usize,
        draw: RowDraw,
    ) -> Vec<CpuTensor<F>> {
        let [p, capacity, _] = blocks[0].shape;
        check(blocks.iter().all(|b| b.shape[..2] == [p, capacity]) && upper <= capacity, "sample_rows blocks");
        check(draw == RowDraw::WithReplacement || count <= upper, "sample_rows: more distinct rows than there are");
        let indices = |k: RngKey| match draw {
            RowDraw::WithReplacement => self.random_indices(k, offset, upper, count),
            RowDraw::WithoutReplacement => {
                (0..count as u32).map(|i| rng::distinct_below(k, offset, i, upper as u32) as usize).collect()
            }
        };
        // Flat row indices: run r's rows come from its own stream, within its own rows.
        let rows: Vec<usize> =
            (0..p).flat_map(|r| indices(key.run(r)).into_iter().map(move |i| r * capacity + i)).collect();
        blocks
            .iter()
            .map(|b| {
                let cols = b.shape[2];
                CpuTensor { data: super::tensor::rows_of(&b.data, cols, cols, &rows), shape: [p, count, cols] }
            })
            .collect()
    }
}
