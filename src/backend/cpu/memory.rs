//! Tensors made, filled and read back: on the CPU the host's memory is the device's, so these
//! convert between `f32` and the element type and copy.

use super::{check, CpuBackend, CpuTensor, Real};
use crate::backend::{MemoryOps, Shape};

impl<F: Real> MemoryOps for CpuBackend<F> {
    type Tensor = CpuTensor<F>;
    type Index = Vec<usize>;

    fn zeros(&self, shape: Shape) -> CpuTensor<F> {
        CpuTensor::zeros(shape)
    }

    fn upload(&self, data: &[f32], shape: Shape) -> CpuTensor<F> {
        check(data.len() == shape.iter().product::<usize>(), "upload data length");
        CpuTensor { data: data.iter().map(|&x| F::of(x as f64)).collect(), shape }
    }

    fn duplicate(&self, t: &CpuTensor<F>) -> CpuTensor<F> {
        t.clone()
    }

    fn download(&self, t: &CpuTensor<F>) -> Vec<f32> {
        t.data.iter().map(|x| x.f64() as f32).collect()
    }

    fn shape(&self, t: &CpuTensor<F>) -> Shape {
        t.shape
    }

    fn write_rows(&self, dst: &mut CpuTensor<F>, row: usize, data: &[f32]) {
        let cols = dst.shape[2];
        check(data.len().is_multiple_of(cols) && row * cols + data.len() <= dst.data.len(), "write_rows");
        for (d, &s) in dst.data[row * cols..row * cols + data.len()].iter_mut().zip(data) {
            *d = F::of(s as f64);
        }
    }

    fn output_group(&self, shapes: &[Shape]) -> Vec<CpuTensor<F>> {
        // Operations here make new tensors and put them in place of their outputs, so the
        // members hold nothing until then.
        shapes.iter().map(|&shape| CpuTensor { data: Vec::new(), shape }).collect()
    }
}
