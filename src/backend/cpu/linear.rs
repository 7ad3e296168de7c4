//! Linear layers: `act(x·W + b)` and its backward, on the two-core GEMM split.

use super::split::{gemm_split, made_in_parts, per_run, split_rows, Cores, SPLIT_ELEMENTWISE, SPLIT_MIN_WORK};
use super::{check, wide, CpuBackend, CpuTensor, Real, Strided};
use crate::backend::{Activation, InputGrad, LinearGrads, LinearOps};

impl<F: Real> LinearOps for CpuBackend<F> {
    fn linear(&self, x: &CpuTensor<F>, w: &CpuTensor<F>, b: &CpuTensor<F>, act: Activation) -> CpuTensor<F> {
        let [p, rows, inp] = x.shape;
        let [pw, _, out] = w.shape;
        check(p % pw == 0 && w.shape == [pw, inp, out] && b.shape == [pw, 1, out], "linear operands");
        made_in_parts([p, rows, out], |y| {
            per_run(y, rows * out, p * rows * inp * out, |r, yr, cores| {
                let (x, w, b) = (Strided::row_major(x.run(r), rows, inp), w.run(r % pw), b.run(r % pw));
                // Product, bias and activation on each half of the rows where the product splits.
                split_rows(cores, rows, out, rows * inp * out, yr, |first, part| {
                    let x = x.rows_of(first, part.len() / out);
                    let yh = part.product(x, Strided::row_major(w, inp, out));
                    let relu = act == Activation::Relu;
                    wide(|| {
                        for row in yh.chunks_mut(out) {
                            for (v, &bias) in row.iter_mut().zip(b) {
                                *v = if relu { (*v + bias).max(F::ZERO) } else { *v + bias };
                            }
                        }
                    });
                });
            })
        })
    }

    fn linear_backward(
        &self,
        x: &CpuTensor<F>,
        w: &CpuTensor<F>,
        y: &CpuTensor<F>,
        dy: &CpuTensor<F>,
        act: Activation,
        dx: InputGrad,
        into: Option<LinearGrads<&mut CpuTensor<F>>>,
    ) -> Option<CpuTensor<F>> {
        let [p, rows, inp] = x.shape;
        let out = w.shape[2];
        check(y.shape == [p, rows, out] && dy.shape == y.shape, "linear_backward operands");
        let (want_dx, want_grads) = (dx == InputGrad::Computed, into.is_some());
        // dL/d(pre-activation): ReLU passes the gradient where its output was positive.
        let dz = match act {
            Activation::Identity => std::borrow::Cow::Borrowed(dy),
            Activation::Relu => std::borrow::Cow::Owned(made_in_parts(dy.shape, |dz| {
                split_rows(Cores::Both, p * rows, out, p * rows * out * SPLIT_ELEMENTWISE, dz, |first, part| {
                    let at = first * out;
                    let mask = dy.data[at..].iter().zip(&y.data[at..]);
                    wide(|| part.init_from(mask.map(|(&g, &v)| if v > F::ZERO { g } else { F::ZERO })));
                })
            })),
        };
        // dx = dz · Wᵀ and dW = xᵀ · dz (transposes read through strides). `cores` lets a single
        // run's product use both cores.
        let dx_of = |cores: Cores| {
            made_in_parts([p, rows, inp], |dx| {
                per_run(dx, rows * inp, p * rows * out * inp, |r, dxr, run_cores| {
                    let (a, b) = (Strided::row_major(dz.run(r), rows, out), Strided::transpose_of(w.run(r), out, inp));
                    gemm_split(cores.min(run_cores), a, b, dxr);
                })
            })
        };
        let dw_of = |cores: Cores| {
            made_in_parts([p, inp, out], |dw| {
                per_run(dw, inp * out, p * inp * rows * out, |r, dwr, run_cores| {
                    let (a, b) = (Strided::transpose_of(x.run(r), inp, rows), Strided::row_major(dz.run(r), rows, out));
                    gemm_split(cores.min(run_cores), a, b, dwr);
                })
            })
        };
        let db_of = || {
            let mut db = CpuTensor::zeros([p, 1, out]);
            for r in 0..p {
                let dbr = &mut db.data[r * out..(r + 1) * out];
                wide(|| {
                    for row in dz.run(r).chunks(out) {
                        for (d, &g) in dbr.iter_mut().zip(row) {
                            *d += g;
                        }
                    }
                });
            }
            db
        };
        let (dx, grads) = if p == 1 && want_dx && want_grads && rows * inp * out >= SPLIT_MIN_WORK {
            // One run needing both: the two products side by side, one per core, each whole; the
            // bias's sums beside the input gradient, whose product is the quicker (a transposed A
            // is packed one column at a time).
            let dx_db = std::sync::Mutex::new(None);
            let mut dw = None;
            super::pair::join(
                || dw = Some(dw_of(Cores::One)),
                || *dx_db.lock().expect("one user") = Some((dx_of(Cores::One), db_of())),
            );
            let (dx, db) = dx_db.into_inner().expect("one user").expect("the helper ran");
            (Some(dx), dw.map(|weight| LinearGrads { weight, bias: db }))
        } else {
            (
                want_dx.then(|| dx_of(Cores::Both)),
                want_grads.then(|| LinearGrads { weight: dw_of(Cores::Both), bias: db_of() }),
            )
        };
        if let (Some(into), Some(grads)) = (into, grads) {
            check(into.weight.shape == w.shape && into.bias.shape == [p, 1, out], "linear_backward gradients");
            *into.weight = grads.weight;
            *into.bias = grads.bias;
        }
        dx
    }
}

#[cfg(test)]
mod tests {
    use super::super::CpuBackend;
    use super::*;
    use crate::backend::prelude::*;
    use crate::rng::{self, RngKey};

    /// `relu?(x·W + b)` and its backward by the definitions, in f64, for run `r`.
    fn reference(
        x: &CpuTensor<f32>,
        w: &CpuTensor<f32>,
        b: &CpuTensor<f32>,
        dy: &CpuTensor<f32>,
        r: usize,
    ) -> [Vec<f64>; 4] {
        let [_, rows, inp] = x.shape;
        let out = w.shape[2];
        let (x, w, b, dy) = (x.run(r), w.run(r), b.run(r), dy.run(r));
        let mut y = vec![0.0; rows * out];
        for i in 0..rows {
            for j in 0..out {
                let z: f64 = b[j] as f64 + (0..inp).map(|p| x[i * inp + p] as f64 * w[p * out + j] as f64).sum::<f64>();
                y[i * out + j] = z.max(0.0);
            }
        }
        let dz: Vec<f64> = dy.iter().zip(&y).map(|(&g, &v)| if v > 0.0 { g as f64 } else { 0.0 }).collect();
        let mut dx = vec![0.0; rows * inp];
        let mut dw = vec![0.0; inp * out];
        let mut db = vec![0.0; out];
        for i in 0..rows {
            for j in 0..out {
                let g = dz[i * out + j];
                db[j] += g;
                for p in 0..inp {
                    dx[i * inp + p] += g * w[p * out + j] as f64;
                    dw[p * out + j] += g * x[i * inp + p] as f64;
                }
            }
        }
        [y, dx, dw, db]
    }

    #[test]
    fn linear_and_its_backward_match_the_definitions_whether_or_not_products_split() {
        let be = CpuBackend::<f32>::new();
        let key = RngKey::new(3, rng::Stream::Init);
        // 64·80·70 multiply-adds is above SPLIT_MIN_WORK, so one run splits its rows across the
        // two cores, two runs go one per core and three two on one core and one on the other;
        // 8·5·6 never splits, and its runs go one after another on one core.
        for &(rows, inp, out) in &[(64, 80, 70), (8, 5, 6)] {
            for runs in 1..=3 {
                let x = be.normal(&key.axis(), 0, [runs, rows, inp]);
                let w = be.normal(&key.axis(), 100_000, [runs, inp, out]);
                let b = be.normal(&key.axis(), 200_000, [runs, 1, out]);
                let dy = be.normal(&key.axis(), 300_000, [runs, rows, out]);
                let y = be.linear(&x, &w, &b, Activation::Relu);
                let (dx, grads) =
                    crate::backend::linear_backward_alone(&be, &x, &w, &y, &dy, Activation::Relu, InputGrad::Computed);
                let got = [&y, &dx.expect("asked for dx"), &grads.weight, &grads.bias];
                for r in 0..runs {
                    let want = reference(&x, &w, &b, &dy, r);
                    for (name, (got, want)) in ["y", "dx", "dW", "db"].iter().zip(got.iter().zip(&want)) {
                        for (i, (&g, &e)) in got.run(r).iter().zip(want).enumerate() {
                            assert!(
                                (g as f64 - e).abs() <= 1e-4 * (1.0 + e.abs()),
                                "{rows}×{inp}×{out}, {runs} runs: {name}[{r}][{i}] = {g}, want {e}"
                            );
                        }
                    }
                }
            }
        }
    }
}
