//! The CPU backend: the reference implementation of every operation, and the fallback device.
//!
//! Matrix products run on `matrixmultiply`'s packed GEMM kernels with its thread pool. The
//! element type is generic so that gradient checks can run the same code in `f64`.

use std::marker::PhantomData;
use std::mem::MaybeUninit;
use std::sync::atomic::{AtomicUsize, Ordering};

use super::{Activation, AdamStep, Backend, LinearGrads, Shape};
use crate::rng::{self, RngKey};

/// Numbers the CPU backend computes with: `f32` for training, `f64` for gradient checks.
pub trait Real:
    Copy
    + Send
    + Sync
    + PartialOrd
    + std::fmt::Debug
    + std::ops::Add<Output = Self>
    + std::ops::Sub<Output = Self>
    + std::ops::Mul<Output = Self>
    + std::ops::Div<Output = Self>
    + std::ops::Neg<Output = Self>
    + std::ops::AddAssign
    + 'static
{
    /// Zero.
    const ZERO: Self;
    /// One.
    const ONE: Self;
    /// Conversion from f64 (rounding for f32).
    fn of(x: f64) -> Self;
    /// Conversion to f64.
    fn f64(self) -> f64;
    /// e^x.
    fn exp(self) -> Self;
    /// ln x.
    fn ln(self) -> Self;
    /// tanh x.
    fn tanh(self) -> Self;
    /// √x.
    fn sqrt(self) -> Self;
    /// The larger of two numbers (vectorises, unlike a branch).
    fn max(self, other: Self) -> Self;
    /// `C ← A·B` for A and B read through arbitrary strides and a row-major m×n block C, every
    /// one of whose numbers is written (so C may be uninitialised).
    #[allow(clippy::too_many_arguments)]
    fn product(
        m: usize,
        k: usize,
        n: usize,
        a: &[Self],
        rsa: isize,
        csa: isize,
        b: &[Self],
        rsb: isize,
        csb: isize,
        c: &mut [MaybeUninit<Self>],
    );
}

macro_rules! real {
    ($t:ty, $gemm:path) => {
        impl Real for $t {
            const ZERO: Self = 0.0;
            const ONE: Self = 1.0;
            fn of(x: f64) -> Self {
                x as $t
            }
            fn f64(self) -> f64 {
                self as f64
            }
            fn exp(self) -> Self {
                <$t>::exp(self)
            }
            fn ln(self) -> Self {
                <$t>::ln(self)
            }
            fn tanh(self) -> Self {
                <$t>::tanh(self)
            }
            fn sqrt(self) -> Self {
                <$t>::sqrt(self)
            }
            fn max(self, other: Self) -> Self {
                <$t>::max(self, other)
            }
            fn product(
                m: usize,
                k: usize,
                n: usize,
                a: &[Self],
                rsa: isize,
                csa: isize,
                b: &[Self],
                rsb: isize,
                csb: isize,
                c: &mut [MaybeUninit<Self>],
            ) {
                assert!(c.len() >= m * n);
                // SAFETY: the caller's strides address `a` as m×k and `b` as k×n within their
                // slices (checked by the debug assertions of each call site's shape checks), and
                // `c` is a contiguous row-major m×n block of at least m·n elements. With β = 0,
                // matrixmultiply writes C without reading it ("C does not need to be
                // initialized").
                unsafe {
                    $gemm(
                        m,
                        k,
                        n,
                        1.0,
                        a.as_ptr(),
                        rsa,
                        csa,
                        b.as_ptr(),
                        rsb,
                        csb,
                        0.0,
                        c.as_mut_ptr().cast(),
                        n as isize,
                        1,
                    );
                }
            }
        }
    };
}
real!(f32, matrixmultiply::sgemm);
real!(f64, matrixmultiply::dgemm);

/// A tensor in host memory: `data` is row-major `[runs, rows, cols]`.
#[derive(Debug, Clone, PartialEq)]
pub struct CpuTensor<F> {
    /// The numbers.
    pub data: Vec<F>,
    /// `[runs, rows, cols]`.
    pub shape: Shape,
}

impl<F: Real> CpuTensor<F> {
    fn zeros(shape: Shape) -> Self {
        Self { data: vec![F::ZERO; shape.iter().product()], shape }
    }
    fn map(&self, f: impl Fn(F) -> F) -> Self {
        Self { data: self.data.iter().map(|&x| f(x)).collect(), shape: self.shape }
    }
    fn run(&self, p: usize) -> &[F] {
        let n = self.shape[1] * self.shape[2];
        &self.data[p * n..(p + 1) * n]
    }
    fn label(&self, i: usize) -> usize {
        self.data[i].f64() as usize
    }
    /// Run p's softmax width (at most `k`) and ln n, from a `[P, 1, 2]` skills table.
    fn softmax_of(&self, p: usize, k: usize) -> (usize, F) {
        let width = self.label(2 * p);
        check(width >= 1 && width <= k, "softmax width within the logits");
        (width, self.data[2 * p + 1])
    }
    /// `parts` (of one shape) one after another along the run axis.
    fn stacked(parts: &[Self]) -> Self {
        let [p, r, c] = parts[0].shape;
        check(parts.iter().all(|t| t.shape == [p, r, c]), "stacked shapes");
        Self { data: parts.iter().flat_map(|t| t.data.iter().copied()).collect(), shape: [p * parts.len(), r, c] }
    }
}

/// The CPU device, computing in `F`.
#[derive(Debug, Clone, Copy, Default)]
pub struct CpuBackend<F = f32>(PhantomData<F>);

impl<F: Real> CpuBackend<F> {
    /// The CPU backend. Matrix products use `MATMUL_NUM_THREADS` threads (default: every
    /// physical core).
    pub fn new() -> Self {
        keep_freed_memory();
        Self(PhantomData)
    }
}

/// Every operation allocates its outputs; without this, glibc maps and unmaps each large block
/// afresh and the page faults cost more than the arithmetic of the small products.
fn keep_freed_memory() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        #[cfg(target_env = "gnu")]
        // SAFETY: mallopt only changes allocator thresholds; it is called once, before the
        // backend allocates.
        unsafe {
            libc::mallopt(libc::M_MMAP_THRESHOLD, 256 << 20);
            libc::mallopt(libc::M_TRIM_THRESHOLD, 1 << 30);
        }
    });
}

fn check(cond: bool, what: &str) {
    assert!(cond, "shape mismatch: {what}");
}

impl<F: Real> Backend for CpuBackend<F> {
    type Tensor = CpuTensor<F>;
    type Index = Vec<usize>;

    fn name(&self) -> String {
        format!("cpu ({} GEMM threads)", gemm_threads())
    }

    fn zeros(&self, shape: Shape) -> CpuTensor<F> {
        CpuTensor::zeros(shape)
    }

    fn output_group(&self, shapes: &[Shape]) -> Vec<CpuTensor<F>> {
        // Operations here make new tensors and put them in place of their outputs, so the
        // members hold nothing until then.
        shapes.iter().map(|&shape| CpuTensor { data: Vec::new(), shape }).collect()
    }

    fn upload(&self, data: &[f32], shape: Shape) -> CpuTensor<F> {
        check(data.len() == shape.iter().product::<usize>(), "upload data length");
        CpuTensor { data: data.iter().map(|&x| F::of(x as f64)).collect(), shape }
    }

    fn download(&self, t: &CpuTensor<F>) -> Vec<f32> {
        t.data.iter().map(|x| x.f64() as f32).collect()
    }

    fn duplicate(&self, t: &CpuTensor<F>) -> CpuTensor<F> {
        t.clone()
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

    fn gather_rows(&self, src: &CpuTensor<F>, idx: &Vec<usize>) -> CpuTensor<F> {
        let cols = src.shape[2];
        let mut out = CpuTensor::zeros([1, idx.len(), cols]);
        for (o, &i) in out.data.chunks_mut(cols).zip(idx) {
            check(i < src.shape[1], "gather_rows index");
            o.copy_from_slice(&src.data[i * cols..(i + 1) * cols]);
        }
        out
    }

    fn slice_cols(&self, t: &CpuTensor<F>, start: usize, len: usize) -> CpuTensor<F> {
        let [p, r, c] = t.shape;
        check(start + len <= c, "slice_cols range");
        let data = t.data.chunks(c).flat_map(|row| row[start..start + len].iter().copied()).collect();
        CpuTensor { data, shape: [p, r, len] }
    }

    fn concat_cols(&self, parts: &[&CpuTensor<F>]) -> CpuTensor<F> {
        let [p, r, _] = parts[0].shape;
        check(parts.iter().all(|t| t.shape[0] == p && t.shape[1] == r), "concat_cols runs and rows");
        let c: usize = parts.iter().map(|t| t.shape[2]).sum();
        let mut data = Vec::with_capacity(p * r * c);
        for row in 0..p * r {
            for t in parts {
                let w = t.shape[2];
                data.extend_from_slice(&t.data[row * w..(row + 1) * w]);
            }
        }
        CpuTensor { data, shape: [p, r, c] }
    }

    fn repeat_runs(&self, t: &CpuTensor<F>, times: usize) -> CpuTensor<F> {
        let [p, r, c] = t.shape;
        CpuTensor { data: t.data.repeat(times), shape: [p * times, r, c] }
    }

    fn sum_runs(&self, t: &CpuTensor<F>, times: usize) -> CpuTensor<F> {
        let [pt, r, c] = t.shape;
        check(pt % times == 0, "sum_runs groups");
        let n = pt / times * r * c;
        let mut out = CpuTensor::zeros([pt / times, r, c]);
        for group in t.data.chunks(n) {
            for (o, &x) in out.data.iter_mut().zip(group) {
                *o += x;
            }
        }
        out
    }

    fn one_hot(&self, z: &CpuTensor<F>, width: usize) -> CpuTensor<F> {
        let [p, r, c] = z.shape;
        check(c == 1, "one_hot labels are one column");
        let mut out = CpuTensor::zeros([p, r, width]);
        for i in 0..p * r {
            let k = z.label(i);
            check(k < width, "one_hot label below width");
            out.data[i * width + k] = F::ONE;
        }
        out
    }

    fn concat_one_hot(&self, stacks: &[&CpuTensor<F>], z: &CpuTensor<F>, width: usize) -> CpuTensor<F> {
        let hot = self.one_hot(z, width);
        let parts: Vec<CpuTensor<F>> = stacks.iter().map(|t| self.concat_cols(&[t, &hot])).collect();
        CpuTensor::stacked(&parts)
    }

    fn runs(&self, t: &CpuTensor<F>, start: usize, count: usize) -> CpuTensor<F> {
        let [p, r, c] = t.shape;
        check(start + count <= p, "runs range");
        CpuTensor { data: t.data[start * r * c..(start + count) * r * c].to_vec(), shape: [count, r, c] }
    }

    fn mean(&self, t: &CpuTensor<F>) -> CpuTensor<F> {
        let [p, r, c] = t.shape;
        let n = F::of((r * c) as f64);
        let data = (0..p).map(|i| t.run(i).iter().fold(F::ZERO, |a, &x| a + x) / n).collect();
        CpuTensor { data, shape: [p, 1, 1] }
    }

    fn normal(&self, key: RngKey, offset: u64, shape: Shape) -> CpuTensor<F> {
        let per_run = (shape[1] * shape[2]) as u64;
        let data = (0..shape[0] as u64)
            .flat_map(|p| {
                let k = key.run(p as usize);
                (0..per_run).map(move |i| F::of(rng::normal(k, offset + i) as f64))
            })
            .collect();
        CpuTensor { data, shape }
    }

    fn normal_pair(&self, key: RngKey, offset: u64, shape: Shape) -> CpuTensor<F> {
        let per_run = (shape[1] * shape[2]) as u64;
        CpuTensor::stacked(&[self.normal(key, offset, shape), self.normal(key, offset + per_run, shape)])
    }

    fn random_indices(&self, key: RngKey, offset: u64, upper: usize, count: usize) -> Vec<usize> {
        (0..count as u64).map(|i| rng::below(key, offset + i, upper as u32) as usize).collect()
    }

    fn sample_rows(
        &self,
        blocks: &[&CpuTensor<F>],
        key: RngKey,
        offset: u64,
        upper: usize,
        count: usize,
    ) -> Vec<CpuTensor<F>> {
        let [p, capacity, _] = blocks[0].shape;
        check(blocks.iter().all(|b| b.shape[..2] == [p, capacity]) && upper <= capacity, "sample_rows blocks");
        // Flat row indices: run r's rows come from its own stream, within its own rows.
        let rows: Vec<usize> = (0..p)
            .flat_map(|r| {
                self.random_indices(key.run(r), offset, upper, count).into_iter().map(move |i| r * capacity + i)
            })
            .collect();
        blocks
            .iter()
            .map(|b| {
                let cols = b.shape[2];
                let data = rows.iter().flat_map(|&i| b.data[i * cols..(i + 1) * cols].iter().copied()).collect();
                CpuTensor { data, shape: [p, count, cols] }
            })
            .collect()
    }

    fn linear(&self, x: &CpuTensor<F>, w: &CpuTensor<F>, b: &CpuTensor<F>, act: Activation) -> CpuTensor<F> {
        let [p, rows, inp] = x.shape;
        let [pw, _, out] = w.shape;
        check(p % pw == 0 && w.shape == [pw, inp, out] && b.shape == [pw, 1, out], "linear operands");
        made_in_parts([p, rows, out], |y| {
            per_run(y, rows * out, |r, yr, split| {
                let (w, b) = (w.run(r % pw), b.run(r % pw));
                // Product, bias and activation on each half of the rows where the product splits.
                split_rows(split, rows, out, rows * inp * out, yr, |first, part| {
                    let m = part.len() / out;
                    let yh = part.product(m, inp, out, &x.run(r)[first * inp..], inp as isize, 1, w, out as isize, 1);
                    let relu = act == Activation::Relu;
                    for row in yh.chunks_mut(out) {
                        for (v, &bias) in row.iter_mut().zip(b) {
                            *v = if relu { (*v + bias).max(F::ZERO) } else { *v + bias };
                        }
                    }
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
        want_dx: bool,
        into: Option<LinearGrads<&mut CpuTensor<F>>>,
    ) -> Option<CpuTensor<F>> {
        let [p, rows, inp] = x.shape;
        let out = w.shape[2];
        check(y.shape == [p, rows, out] && dy.shape == y.shape, "linear_backward operands");
        let want_grads = into.is_some();
        // dL/d(pre-activation): ReLU passes the gradient where its output was positive.
        let dz = match act {
            Activation::Identity => std::borrow::Cow::Borrowed(dy),
            Activation::Relu => std::borrow::Cow::Owned(made_in_parts(dy.shape, |dz| {
                split_rows(true, p * rows, out, p * rows * out * SPLIT_ELEMENTWISE, dz, |first, part| {
                    let at = first * out;
                    let mask = dy.data[at..].iter().zip(&y.data[at..]);
                    part.init_from(mask.map(|(&g, &v)| if v > F::ZERO { g } else { F::ZERO }));
                })
            })),
        };
        // dx = dz · Wᵀ and dW = xᵀ · dz (transposes read through strides). `split` lets a single
        // run's product use both cores.
        let dx_of = |split: bool| {
            made_in_parts([p, rows, inp], |dx| {
                per_run(dx, rows * inp, |r, dxr, one_run| {
                    let (a, b) = (dz.run(r), w.run(r));
                    gemm_split(split && one_run, rows, out, inp, a, out as isize, 1, b, 1, out as isize, dxr);
                })
            })
        };
        let grads_of = |split: bool| {
            let dw = made_in_parts([p, inp, out], |dw| {
                per_run(dw, inp * out, |r, dwr, one_run| {
                    let (a, b) = (x.run(r), dz.run(r));
                    gemm_split(split && one_run, inp, rows, out, a, 1, inp as isize, b, out as isize, 1, dwr);
                })
            });
            let mut db = CpuTensor::zeros([p, 1, out]);
            for r in 0..p {
                let dbr = &mut db.data[r * out..(r + 1) * out];
                for row in dz.run(r).chunks(out) {
                    for (d, &g) in dbr.iter_mut().zip(row) {
                        *d += g;
                    }
                }
            }
            LinearGrads { weight: dw, bias: db }
        };
        let (dx, grads) = if p == 1 && want_dx && want_grads && rows * inp * out >= SPLIT_MIN_WORK {
            // One run needing both: the two products side by side, one per core, each whole.
            let dx = std::sync::Mutex::new(None);
            let mut grads = None;
            super::pair::join(|| grads = Some(grads_of(false)), || *dx.lock().expect("one user") = Some(dx_of(false)));
            (dx.into_inner().expect("one user"), grads)
        } else {
            (want_dx.then(|| dx_of(true)), want_grads.then(|| grads_of(true)))
        };
        if let (Some(into), Some(grads)) = (into, grads) {
            check(into.weight.shape == w.shape && into.bias.shape == [p, 1, out], "linear_backward gradients");
            *into.weight = grads.weight;
            *into.bias = grads.bias;
        }
        dx
    }

    fn tanh_gaussian(&self, head: &CpuTensor<F>, eps: &CpuTensor<F>) -> (CpuTensor<F>, CpuTensor<F>) {
        let [p, rows, two_a] = head.shape;
        let a = two_a / 2;
        check(eps.shape == [p, rows, a], "tanh_gaussian noise");
        let mut action = CpuTensor::zeros([p, rows, a]);
        let mut logp = CpuTensor::zeros([p, rows, 1]);
        let half_log_2pi = F::of(0.5 * (2.0 * std::f64::consts::PI).ln());
        for i in 0..p * rows {
            let h = &head.data[i * two_a..(i + 1) * two_a];
            let mut lp = F::ZERO;
            for j in 0..a {
                let log_std = clamp_log_std(h[a + j]);
                let e = eps.data[i * a + j];
                let act = (h[j] + log_std.exp() * e).tanh();
                action.data[i * a + j] = act;
                // Gaussian log-density at u = μ + σ·eps, then the tanh change of variables
                // (SAC paper, appendix C; the 1e-6 keeps the log finite as |a| → 1).
                lp += F::of(-0.5) * e * e - log_std - half_log_2pi;
                lp += -(F::ONE - act * act + F::of(1e-6)).ln();
            }
            logp.data[i] = lp;
        }
        (action, logp)
    }

    fn tanh_mean(&self, head: &CpuTensor<F>) -> CpuTensor<F> {
        let a = head.shape[2] / 2;
        let mean = self.slice_cols(head, 0, a);
        mean.map(|m| m.tanh())
    }

    fn tanh_gaussian_backward(
        &self,
        head: &CpuTensor<F>,
        eps: &CpuTensor<F>,
        d_action: &CpuTensor<F>,
        d_logp: &CpuTensor<F>,
    ) -> CpuTensor<F> {
        let [p, rows, two_a] = head.shape;
        let a = two_a / 2;
        check(d_action.shape == [p, rows, a] && d_logp.shape == [p, rows, 1], "tanh_gaussian_backward");
        let mut d_head = CpuTensor::zeros(head.shape);
        for i in 0..p * rows {
            let h = &head.data[i * two_a..(i + 1) * two_a];
            let gl = d_logp.data[i];
            for j in 0..a {
                let raw = h[a + j];
                let log_std = clamp_log_std(raw);
                let std = log_std.exp();
                let e = eps.data[i * a + j];
                let act = (h[j] + std * e).tanh();
                let one_minus = F::ONE - act * act;
                // u = μ + σ·eps reaches the loss through a = tanh u and through the
                // correction −log(1 − a² + 1e-6); the Gaussian term depends on σ only.
                let du = d_action.data[i * a + j] * one_minus
                    + gl * F::of(2.0) * act * one_minus / (one_minus + F::of(1e-6));
                d_head.data[i * two_a + j] = du;
                let inside = raw > F::of(LOG_STD_MIN) && raw < F::of(LOG_STD_MAX);
                d_head.data[i * two_a + a + j] = if inside { du * std * e - gl } else { F::ZERO };
            }
        }
        d_head
    }

    fn soft_target(
        &self,
        reward: &CpuTensor<F>,
        done: &CpuTensor<F>,
        q_next: &CpuTensor<F>,
        logp_next: &CpuTensor<F>,
        log_alpha: &CpuTensor<F>,
        gamma: f32,
    ) -> CpuTensor<F> {
        let [p, rows, _] = reward.shape;
        check(
            done.shape == reward.shape
                && q_next.shape == [2 * p, rows, 1]
                && logp_next.shape == reward.shape
                && log_alpha.shape == [p, 1, 1],
            "soft_target operands",
        );
        let g = F::of(gamma as f64);
        let mut y = CpuTensor::zeros(reward.shape);
        for r in 0..p {
            let alpha = log_alpha.data[r].exp();
            for b in 0..rows {
                let i = r * rows + b;
                let soft_v = twin_min(q_next, i).0 - alpha * logp_next.data[i];
                y.data[i] = reward.data[i] + g * (F::ONE - done.data[i]) * soft_v;
            }
        }
        y
    }

    fn mse_twin(&self, q: &CpuTensor<F>, target: &CpuTensor<F>) -> (CpuTensor<F>, CpuTensor<F>) {
        let [pp, rows, _] = q.shape;
        let p = pp / 2;
        check(target.shape == [p, rows, 1], "mse_twin target");
        let inv = F::ONE / F::of(rows as f64);
        let mut loss = CpuTensor::zeros([p, 1, 1]);
        let mut dq = CpuTensor::zeros(q.shape);
        for c in 0..2 {
            for r in 0..p {
                for b in 0..rows {
                    let i = (c * p + r) * rows + b;
                    let diff = q.data[i] - target.data[r * rows + b];
                    loss.data[r] += diff * diff * inv;
                    dq.data[i] = F::of(2.0) * diff * inv;
                }
            }
        }
        (loss, dq)
    }

    fn actor_loss(
        &self,
        logp: &CpuTensor<F>,
        q: &CpuTensor<F>,
        log_alpha: &CpuTensor<F>,
    ) -> (CpuTensor<F>, CpuTensor<F>, CpuTensor<F>) {
        let [p, rows, _] = logp.shape;
        check(q.shape == [2 * p, rows, 1] && log_alpha.shape == [p, 1, 1], "actor_loss operands");
        let inv = F::ONE / F::of(rows as f64);
        let mut loss = CpuTensor::zeros([p, 1, 1]);
        let mut d_logp = CpuTensor::zeros(logp.shape);
        let mut d_q = CpuTensor::zeros(q.shape);
        for r in 0..p {
            let alpha = log_alpha.data[r].exp();
            for b in 0..rows {
                let i = r * rows + b;
                let (min_q, at) = twin_min(q, i);
                loss.data[r] += (alpha * logp.data[i] - min_q) * inv;
                d_logp.data[i] = alpha * inv;
                d_q.data[at] = -inv;
            }
        }
        (loss, d_logp, d_q)
    }

    fn alpha_grad(&self, logp: &CpuTensor<F>, target_entropy: f32) -> CpuTensor<F> {
        let m = self.mean(logp);
        m.map(|x| -(x + F::of(target_entropy as f64)))
    }

    fn log_softmax_pick(
        &self,
        logits: &CpuTensor<F>,
        z: &CpuTensor<F>,
        skills: &CpuTensor<F>,
        shifted: bool,
    ) -> (CpuTensor<F>, CpuTensor<F>) {
        let [p, rows, k] = logits.shape;
        check(z.shape == [p, rows, 1] && skills.shape == [p, 1, 2], "log_softmax_pick operands");
        let mut logq = CpuTensor::zeros([p, rows, 1]);
        let mut hit = CpuTensor::zeros([p, rows, 1]);
        for i in 0..p * rows {
            let (active, ln_n) = skills.softmax_of(i / rows, k);
            let row = &logits.data[i * k..i * k + active];
            let (lse, argmax) = log_sum_exp(row);
            let label = z.label(i);
            check(label < active, "log_softmax_pick label is an active skill");
            logq.data[i] = row[label] - lse + if shifted { ln_n } else { F::ZERO };
            hit.data[i] = if argmax == label { F::ONE } else { F::ZERO };
        }
        (logq, hit)
    }

    fn softmax_cross_entropy(
        &self,
        logits: &CpuTensor<F>,
        z: &CpuTensor<F>,
        skills: &CpuTensor<F>,
    ) -> (CpuTensor<F>, CpuTensor<F>) {
        let [p, rows, k] = logits.shape;
        check(z.shape == [p, rows, 1] && skills.shape == [p, 1, 2], "softmax_cross_entropy operands");
        let inv = F::ONE / F::of(rows as f64);
        let mut loss = CpuTensor::zeros([p, 1, 1]);
        let mut d = CpuTensor::zeros(logits.shape);
        for i in 0..p * rows {
            let (active, _) = skills.softmax_of(i / rows, k);
            let row = &logits.data[i * k..i * k + active];
            let (lse, _) = log_sum_exp(row);
            let label = z.label(i);
            check(label < active, "softmax_cross_entropy label is an active skill");
            loss.data[i / rows] += (lse - row[label]) * inv;
            for (j, (&x, g)) in row.iter().zip(&mut d.data[i * k..i * k + active]).enumerate() {
                let target = if j == label { F::ONE } else { F::ZERO };
                *g = ((x - lse).exp() - target) * inv;
            }
        }
        (loss, d)
    }

    fn add_scalar(&self, a: &CpuTensor<F>, s: f32) -> CpuTensor<F> {
        let s = F::of(s as f64);
        a.map(|x| x + s)
    }

    fn adam(
        &self,
        params: &mut [CpuTensor<F>],
        grads: &[CpuTensor<F>],
        m: &mut [CpuTensor<F>],
        v: &mut [CpuTensor<F>],
        s: AdamStep,
    ) {
        check(grads.len() == params.len() && m.len() == params.len() && v.len() == params.len(), "adam groups");
        for (((p, g), m), v) in params.iter_mut().zip(grads).zip(m).zip(v) {
            adam_one(p, g, m, v, s);
        }
    }

    fn polyak(&self, targets: &mut [CpuTensor<F>], sources: &[CpuTensor<F>], tau: f32) {
        check(targets.len() == sources.len(), "polyak groups");
        for (t, s) in targets.iter_mut().zip(sources) {
            polyak_one(t, s, tau);
        }
    }
}

/// The smaller of the two critics' values for row `i` of `q: [2P, B, 1]` (the first on ties), and
/// where it is.
fn twin_min<F: Real>(q: &CpuTensor<F>, i: usize) -> (F, usize) {
    let second = q.data.len() / 2 + i;
    if q.data[i] <= q.data[second] {
        (q.data[i], i)
    } else {
        (q.data[second], second)
    }
}

/// One Adam step on one tensor.
fn adam_one<F: Real>(
    param: &mut CpuTensor<F>,
    grad: &CpuTensor<F>,
    m: &mut CpuTensor<F>,
    v: &mut CpuTensor<F>,
    s: AdamStep,
) {
    check(grad.shape == param.shape && m.shape == param.shape && v.shape == param.shape, "adam operands");
    let (c1, c2) = s.bias_corrections();
    let (c1, c2) = (F::of(c1), F::of(c2));
    let (b1, b2, lr, eps) = (F::of(s.beta1 as f64), F::of(s.beta2 as f64), F::of(s.lr as f64), F::of(s.eps as f64));
    let step = |p: &mut [F], g: &[F], m: &mut [F], v: &mut [F]| {
        for (((p, &g), m), v) in p.iter_mut().zip(g).zip(m.iter_mut()).zip(v.iter_mut()) {
            *m = b1 * *m + (F::ONE - b1) * g;
            *v = b2 * *v + (F::ONE - b2) * g * g;
            *p = *p - lr * (*m / c1) / ((*v / c2).sqrt() + eps);
        }
    };
    let n = param.data.len();
    if n < SPLIT_MIN_ELEMENTS {
        return step(&mut param.data, &grad.data, &mut m.data, &mut v.data);
    }
    // Large tensors: each half on its own core (elementwise, so the split changes nothing).
    let h = n / 2;
    let (p0, p1) = param.data.split_at_mut(h);
    let (m0, m1) = m.data.split_at_mut(h);
    let (v0, v1) = v.data.split_at_mut(h);
    let second = std::sync::Mutex::new((p1, m1, v1));
    super::pair::join(
        || step(p0, &grad.data[..h], m0, v0),
        || {
            let mut guard = second.lock().expect("one user");
            let (p1, m1, v1) = &mut *guard;
            step(p1, &grad.data[h..], m1, v1)
        },
    );
}

/// Polyak averaging of one tensor.
fn polyak_one<F: Real>(target: &mut CpuTensor<F>, source: &CpuTensor<F>, tau: f32) {
    check(target.shape == source.shape, "polyak operands");
    let tau = F::of(tau as f64);
    let step = |t: &mut [F], s: &[F]| {
        for (t, &s) in t.iter_mut().zip(s) {
            *t = (F::ONE - tau) * *t + tau * s;
        }
    };
    let n = target.data.len();
    if n < SPLIT_MIN_ELEMENTS {
        return step(&mut target.data, &source.data);
    }
    let h = n / 2;
    let (t0, t1) = target.data.split_at_mut(h);
    let t1 = std::sync::Mutex::new(t1);
    super::pair::join(|| step(t0, &source.data[..h]), || step(&mut t1.lock().expect("one user"), &source.data[h..]));
}

/// log σ is clamped to [-20, 2] (as in the SAC reference implementation) so σ stays usable.
pub const LOG_STD_MIN: f64 = -20.0;
/// Upper end of the log σ clamp.
pub const LOG_STD_MAX: f64 = 2.0;

fn clamp_log_std<F: Real>(x: F) -> F {
    let (lo, hi) = (F::of(LOG_STD_MIN), F::of(LOG_STD_MAX));
    if x < lo {
        lo
    } else if x > hi {
        hi
    } else {
        x
    }
}

/// `log Σ exp(row)` computed stably, and the index of the largest entry (first on ties).
fn log_sum_exp<F: Real>(row: &[F]) -> (F, usize) {
    let mut argmax = 0;
    for (j, &x) in row.iter().enumerate() {
        if x > row[argmax] {
            argmax = j;
        }
    }
    let max = row[argmax];
    let sum = row.iter().fold(F::ZERO, |s, &x| s + (x - max).exp());
    (max + sum.ln(), argmax)
}

/// Elementwise updates of fewer elements than this run on one thread.
const SPLIT_MIN_ELEMENTS: usize = 1 << 15;

/// Products below this many multiply-adds run on one thread: splitting costs more than it saves.
const SPLIT_MIN_WORK: usize = 1 << 18;

/// `C ← A·B` with C's rows split in two halves computed on two threads when the product is
/// large enough. Each half is an independent single-threaded packed GEMM, so the result does not
/// depend on the number of threads.
#[allow(clippy::too_many_arguments)]
fn gemm_split<F: Real>(
    split: bool,
    m: usize,
    k: usize,
    n: usize,
    a: &[F],
    rsa: isize,
    csa: isize,
    b: &[F],
    rsb: isize,
    csb: isize,
    c: Parts<'_, F>,
) {
    split_rows(split, m, n, m * n * k, c, |first, part| {
        let rows = part.len() / n;
        part.product(rows, k, n, &a[first * rsa as usize..], rsa, csa, b, rsb, csb);
    });
}

/// Elementwise work per element counts as this many multiply-adds when deciding to split.
const SPLIT_ELEMENTWISE: usize = 8;

/// A tensor whose parts are first written by the threads that compute them: were one core to
/// zero the whole output first, its cache would own every line, and each write of the other core
/// would have to fetch its line from there (measured: a tenth of an update spent waiting at
/// joins). `fill` must initialise every number through [`Parts`].
fn made_in_parts<F: Real>(shape: Shape, fill: impl FnOnce(Parts<'_, F>)) -> CpuTensor<F> {
    let n = shape.iter().product();
    let mut data = Vec::with_capacity(n);
    let written = AtomicUsize::new(0);
    fill(Parts { cells: &mut data.spare_capacity_mut()[..n], written: &written });
    assert_eq!(written.into_inner(), n, "every part of an output was computed");
    // SAFETY: `Parts`' methods are the only way to reach the cells; each initialises the whole
    // part it consumes and counts it. Parts are disjoint (split borrows, consumed when split or
    // written), so a count of n means all n cells are initialised.
    unsafe { data.set_len(n) };
    CpuTensor { data, shape }
}

/// Uninitialised numbers of an output in [`made_in_parts`], reached only by initialising all
/// of them.
struct Parts<'a, F> {
    cells: &'a mut [MaybeUninit<F>],
    written: &'a AtomicUsize,
}

impl<'a, F: Real> Parts<'a, F> {
    fn split_at(self, mid: usize) -> (Self, Self) {
        let (a, b) = self.cells.split_at_mut(mid);
        (Parts { cells: a, written: self.written }, Parts { cells: b, written: self.written })
    }

    fn len(&self) -> usize {
        self.cells.len()
    }

    /// The numbers of `values`, which must yield exactly one per cell.
    fn init_from(self, values: impl Iterator<Item = F>) -> &'a mut [F] {
        let mut count = 0;
        for (c, v) in self.cells.iter_mut().zip(values) {
            c.write(v);
            count += 1;
        }
        assert_eq!(count, self.cells.len(), "one value per cell");
        self.initialised()
    }

    /// `A·B` (see [`Real::product`]) in these `m·n` cells.
    #[allow(clippy::too_many_arguments)]
    fn product(
        self,
        m: usize,
        k: usize,
        n: usize,
        a: &[F],
        rsa: isize,
        csa: isize,
        b: &[F],
        rsb: isize,
        csb: isize,
    ) -> &'a mut [F] {
        assert_eq!(self.cells.len(), m * n, "the product fills its cells");
        F::product(m, k, n, a, rsa, csa, b, rsb, csb, self.cells);
        self.initialised()
    }

    fn initialised(self) -> &'a mut [F] {
        self.written.fetch_add(self.cells.len(), Ordering::Relaxed);
        // SAFETY: every cell was initialised by the caller (above), and `MaybeUninit<F>` has
        // `F`'s layout.
        unsafe { &mut *(self.cells as *mut [MaybeUninit<F>] as *mut [F]) }
    }
}

/// Run `f(first_row, part)` on the `m` rows of `n` columns in `c` (all of them): in two halves
/// on two cores when `split` is set and `work` (multiply-adds) is large enough, else on all rows
/// here. Each half's result must not depend on where the rows were cut.
fn split_rows<F: Real>(
    split: bool,
    m: usize,
    n: usize,
    work: usize,
    c: Parts<'_, F>,
    f: impl Fn(usize, Parts<'_, F>) + Sync,
) {
    assert_eq!(c.len(), m * n, "split_rows covers its cells");
    if !split || m < 16 || work < SPLIT_MIN_WORK || crate::cores() < 2 {
        return f(0, c);
    }
    let h = m / 2;
    let (top, bottom) = c.split_at(h * n);
    let bottom = std::sync::Mutex::new(Some(bottom));
    super::pair::join(|| f(0, top), || f(h, bottom.lock().expect("one user").take().expect("the helper runs once")));
}

/// Run `f(run, chunk, split)` on each run's `chunk`-long part of `data`. Several runs are
/// independent products and go side by side, half of them on each of two cores (through the
/// spinning helper of [`super::pair`]: a sleeping pool's wake-up costs more than a small product),
/// each unsplit (`split = false`); a single run may split its product (`split = true`).
fn per_run<F: Real>(data: Parts<'_, F>, chunk: usize, f: impl Fn(usize, Parts<'_, F>, bool) + Sync) {
    let runs = data.len() / chunk;
    if runs == 1 {
        return f(0, data, true);
    }
    let each = |first: usize, part: Parts<'_, F>| {
        let written = part.written;
        for (i, cells) in part.cells.chunks_mut(chunk).enumerate() {
            f(first + i, Parts { cells, written }, false);
        }
    };
    let half = runs.div_ceil(2);
    let (first, second) = data.split_at(half * chunk);
    let second = std::sync::Mutex::new(Some(second));
    super::pair::join(
        || each(0, first),
        || each(half, second.lock().expect("one user").take().expect("the helper runs once")),
    );
}

/// The number of threads the CPU backend's matrix products use.
pub fn gemm_threads() -> usize {
    crate::cores().min(2)
}

#[cfg(test)]
mod tests {
    use super::*;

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
        // two cores, two runs go one per core and three go to the thread pool; 8·5·6 never
        // splits.
        for &(rows, inp, out) in &[(64, 80, 70), (8, 5, 6)] {
            for runs in 1..=3 {
                let x = be.normal(key, 0, [runs, rows, inp]);
                let w = be.normal(key, 100_000, [runs, inp, out]);
                let b = be.normal(key, 200_000, [runs, 1, out]);
                let dy = be.normal(key, 300_000, [runs, rows, out]);
                let y = be.linear(&x, &w, &b, Activation::Relu);
                let (dx, grads) = super::super::linear_backward_alone(&be, &x, &w, &y, &dy, Activation::Relu, true);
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
