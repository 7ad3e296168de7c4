//! Multi-layer perceptrons and their Adam state, written against the backend trait.

use crate::backend::{Activation, AdamStep, Backend, InputGrad, LinearGrads, Shape};
use crate::rng::{self, RngKey, Seeds, Stream};

/// How an MLP's first weights are drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Init {
    /// PyTorch's `nn.Linear` default: U(±1/√in) for weights and biases.
    #[default]
    Uniform,
    /// He (Kaiming) normal hidden weights, N(0, 2/in), Xavier-uniform output weights,
    /// U(±√(6/(in + out))) with `out` one head's outputs, zero biases (the paper's published
    /// code).
    HeXavier,
}

/// The sizes of an MLP: `[in, hidden…, out]`, ReLU between layers, none after the last.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MlpConfig {
    /// Layer widths, input first.
    pub sizes: Vec<usize>,
    /// Independent copies along the run axis.
    pub runs: usize,
    /// Output heads the last layer is made of, side by side (the actor's means and log σ): an
    /// output layer of separate heads of `out / heads` outputs each, for Xavier's fan out.
    pub heads: usize,
}

impl MlpConfig {
    /// An MLP with two hidden layers of `hidden`.
    pub fn two_hidden(input: usize, hidden: usize, output: usize, runs: usize) -> Self {
        Self { sizes: vec![input, hidden, hidden, output], runs, heads: 1 }
    }

    /// The same MLP with its output layer counted as `heads` heads side by side.
    pub fn with_heads(self, heads: usize) -> Self {
        Self { heads, ..self }
    }

    /// Weights drawn by `init` from the init stream of `seeds.run(p)` for independent run p (of
    /// `independent`), at positions `offset..`. Run index `c·independent + p` is copy c (a twin
    /// critic) of run p, so each run gets exactly the weights a one-run network of its seed
    /// gets.
    pub fn init<B: Backend>(&self, be: &B, init: Init, seeds: &Seeds, independent: usize, offset: u64) -> Mlp<B> {
        let copies = self.runs / independent;
        let layers = self.sizes.len() - 1;
        let mut pos = offset;
        // Layer `layer`'s weights (rows = fan in) or, with rows 1, its biases.
        let mut draw = |layer: usize, rows: usize, cols: usize, bias: bool| {
            let fan_in = self.sizes[layer];
            let value = |key: RngKey, at: u64| -> f32 {
                match (init, bias) {
                    (Init::Uniform, _) => (2.0 * rng::uniform(key, at) - 1.0) * (1.0 / (fan_in as f32).sqrt()),
                    (Init::HeXavier, true) => 0.0,
                    (Init::HeXavier, false) if layer + 1 < layers => {
                        rng::normal(key, at) * (2.0 / fan_in as f32).sqrt()
                    }
                    (Init::HeXavier, false) => {
                        (2.0 * rng::uniform(key, at) - 1.0) * (6.0 / (fan_in + cols / self.heads) as f32).sqrt()
                    }
                }
            };
            let n = rows * cols;
            let mut data = Vec::with_capacity(self.runs * n);
            for i in 0..self.runs {
                let (copy, run) = (i / independent, i % independent);
                let key = RngKey::new(seeds.run(run), Stream::Init);
                let start = pos + (copy * n) as u64;
                data.extend((0..n as u64).map(|j| value(key, start + j)));
            }
            pos += (copies * n) as u64;
            (data, [self.runs, rows, cols])
        };
        let drawn: Vec<_> = (0..layers)
            .flat_map(|l| {
                let (i, o) = (self.sizes[l], self.sizes[l + 1]);
                [draw(l, i, o, false), draw(l, 1, o, true)]
            })
            .collect();
        let parts: Vec<_> = drawn.iter().map(|(data, shape)| (&data[..], *shape)).collect();
        Mlp { params: be.upload_group(&parts) }
    }

    /// The number of random positions [`MlpConfig::init`] consumes of each run's stream.
    pub fn param_count(&self, independent: usize) -> u64 {
        let copies = self.runs / independent;
        self.sizes.windows(2).map(|io| (copies * (io[0] + 1) * io[1]) as u64).sum()
    }
}

/// An MLP's parameters, `[w0, b0, w1, b1, …]`.
pub struct Mlp<B: Backend> {
    /// Weights `[P, in, out]` and biases `[P, 1, out]`, alternating, stored as one group (see
    /// [`MemoryOps::upload_group`](crate::backend::MemoryOps::upload_group)).
    pub params: Vec<B::Tensor>,
}

/// What a forward pass keeps for its backward pass: the input and each layer's output (layer
/// l's input is layer l − 1's output, so nothing is stored twice).
pub struct MlpCache<T> {
    input: T,
    outputs: Vec<T>,
}

impl<T> MlpCache<T> {
    /// The cache with `f` applied to each tensor (to keep some runs of a stacked pass, say).
    pub fn map(&self, f: impl Fn(&T) -> T) -> MlpCache<T> {
        MlpCache { input: f(&self.input), outputs: self.outputs.iter().map(f).collect() }
    }

    /// The network's output (the last layer's).
    pub fn output(&self) -> &T {
        self.outputs.last().expect("at least one layer")
    }

    fn layer_input(&self, l: usize) -> &T {
        if l == 0 {
            &self.input
        } else {
            &self.outputs[l - 1]
        }
    }
}

impl<B: Backend> Mlp<B> {
    fn layers(&self) -> usize {
        self.params.len() / 2
    }

    fn activation(&self, layer: usize) -> Activation {
        if layer + 1 == self.layers() {
            Activation::Identity
        } else {
            Activation::Relu
        }
    }

    /// The output for `x`, keeping nothing.
    pub fn forward(&self, be: &B, x: &B::Tensor) -> B::Tensor {
        let mut h = be.linear(x, &self.params[0], &self.params[1], self.activation(0));
        for l in 1..self.layers() {
            h = be.linear(&h, &self.params[2 * l], &self.params[2 * l + 1], self.activation(l));
        }
        h
    }

    /// The output for `x` and what the backward pass needs.
    pub fn forward_cached(&self, be: &B, x: &B::Tensor) -> (B::Tensor, MlpCache<B::Tensor>) {
        let mut cache = MlpCache { input: x.clone(), outputs: Vec::with_capacity(self.layers()) };
        for l in 0..self.layers() {
            let y = be.linear(cache.layer_input(l), &self.params[2 * l], &self.params[2 * l + 1], self.activation(l));
            cache.outputs.push(y);
        }
        // The output is small (actions, Q-values, logits); the hidden layers are not copied.
        let out = cache.output().clone();
        (out, cache)
    }

    /// The gradients of the loss with respect to every parameter (in `params` order, one
    /// group), from `dy = dL/doutput`; the input's gradient is not computed.
    pub fn param_grads(&self, be: &B, cache: &MlpCache<B::Tensor>, dy: &B::Tensor) -> Vec<B::Tensor> {
        self.backward(be, cache, dy, Wanted::ParamGrads).1.expect("parameter gradients asked for")
    }

    /// The gradient of the loss with respect to the network's input, from `dy = dL/doutput`,
    /// without the parameters' gradients (the actor's loss reaches the action through the
    /// critics, whose own weights it does not train).
    pub fn input_grad(&self, be: &B, cache: &MlpCache<B::Tensor>, dy: &B::Tensor) -> B::Tensor {
        self.backward(be, cache, dy, Wanted::InputGrad).0.expect("the input gradient asked for")
    }

    /// Backward from `dy = dL/doutput`: dL/dinput or the parameter gradients (in `params`
    /// order, one group), as `wanted` says. Only what is asked for is computed.
    fn backward(
        &self,
        be: &B,
        cache: &MlpCache<B::Tensor>,
        dy: &B::Tensor,
        wanted: Wanted,
    ) -> (Option<B::Tensor>, Option<Vec<B::Tensor>>) {
        let mut grads = (wanted == Wanted::ParamGrads).then(|| be.output_group(&shapes(be, &self.params)));
        let mut d: Option<B::Tensor> = None;
        let mut dx = None;
        for l in (0..self.layers()).rev() {
            let dx_wanted = if l > 0 || wanted == Wanted::InputGrad { InputGrad::Computed } else { InputGrad::Skipped };
            let layer_grads = grads.as_mut().map(|g| match &mut g[2 * l..2 * l + 2] {
                [weight, bias] => LinearGrads { weight, bias },
                _ => unreachable!("a weight and a bias per layer"),
            });
            let dxl = be.linear_backward(
                cache.layer_input(l),
                &self.params[2 * l],
                &cache.outputs[l],
                d.as_ref().unwrap_or(dy),
                self.activation(l),
                dx_wanted,
                layer_grads,
            );
            match dxl {
                Some(next) if l > 0 => d = Some(next),
                other => dx = other,
            }
        }
        (dx, grads)
    }

    /// A copy with parameters in storage of their own (the target critics).
    pub fn duplicate(&self, be: &B) -> Self {
        Self { params: be.duplicate_group(&self.params) }
    }

    /// Polyak-average these parameters towards `source`'s.
    pub fn polyak_towards(&mut self, be: &B, source: &Mlp<B>, tau: f32) {
        be.polyak(&mut self.params, &source.params, tau);
    }
}

/// The shapes of `tensors`, as the group constructors take them.
fn shapes<B: Backend>(be: &B, tensors: &[B::Tensor]) -> Vec<Shape> {
    tensors.iter().map(|t| be.shape(t)).collect()
}

/// Adam's moment estimates for one set of parameters.
pub struct Adam<B: Backend> {
    /// First moments, one per parameter tensor.
    pub m: Vec<B::Tensor>,
    /// Second moments.
    pub v: Vec<B::Tensor>,
    /// Steps taken.
    pub t: u64,
    /// Learning rate.
    pub lr: f32,
}

impl<B: Backend> Adam<B> {
    /// Zero moments shaped like `params`.
    pub fn new(be: &B, params: &[B::Tensor], lr: f32) -> Self {
        let shapes = shapes(be, params);
        Self { m: be.zeros_group(&shapes), v: be.zeros_group(&shapes), t: 0, lr }
    }

    /// One step of Adam (β = 0.9, 0.999; ε = 1e-8, PyTorch's defaults).
    pub fn step(&mut self, be: &B, params: &mut [B::Tensor], grads: &[B::Tensor]) {
        self.t += 1;
        let step = AdamStep { lr: self.lr, beta1: 0.9, beta2: 0.999, eps: 1e-8, t: self.t };
        be.adam(params, grads, &mut self.m, &mut self.v, step);
    }
}

/// Which gradient a network's backward computes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Wanted {
    /// The parameters' gradients, for the network's own optimiser.
    ParamGrads,
    /// The gradient of the network's input, for a loss that reaches another network through it.
    InputGrad,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::backend::prelude::*;
    use crate::backend::CpuBackend;

    /// The mean and variance of `x`.
    fn moments(x: &[f32]) -> (f64, f64) {
        let n = x.len() as f64;
        let mean = x.iter().map(|&v| v as f64).sum::<f64>() / n;
        (mean, x.iter().map(|&v| (v as f64 - mean).powi(2)).sum::<f64>() / n)
    }

    /// Each network's weights at the paper's sizes for Hopper, pooled over 20 seeds, against the
    /// published scheme (kaiming_normal_ hidden weights, N(0, 2/in); xavier_uniform_ output
    /// weights, U(±√(6/(in + out))) per head; zero biases): each layer's mean and variance within
    /// 5 standard errors of the scheme's.
    #[test]
    fn he_xavier_weights_have_the_published_schemes_statistics() {
        let be = CpuBackend::<f32>::new();
        let (obs, act, k, h) = (11, 3, 15, 300);
        let nets = [
            ("actor", MlpConfig::two_hidden(obs + k, h, 2 * act, 1).with_heads(2)),
            ("critic", MlpConfig::two_hidden(obs + k + act, h, 1, 1)),
            ("value", MlpConfig::two_hidden(obs + k, h, 1, 1)),
            ("disc", MlpConfig::two_hidden(obs, h, k, 1)),
        ];
        for (name, cfg) in nets {
            let mut pooled = vec![Vec::new(); 6];
            for seed in 0..20 {
                let mlp = cfg.init(&be, Init::HeXavier, &Seeds::From(seed), 1, 0);
                for (all, t) in pooled.iter_mut().zip(&mlp.params) {
                    all.extend(be.download(t));
                }
            }
            for layer in 0..3 {
                let w = &pooled[2 * layer];
                let (fan_in, out) = (cfg.sizes[layer] as f64, cfg.sizes[layer + 1] as f64);
                let bound_sq = 6.0 / (fan_in + out / cfg.heads as f64);
                // The scheme's variance and fourth central moment of one weight.
                let (var, fourth) = if layer < 2 {
                    let v = 2.0 / fan_in;
                    (v, 3.0 * v * v)
                } else {
                    (bound_sq / 3.0, bound_sq * bound_sq / 5.0)
                };
                let n = w.len() as f64;
                let (mean, sample_var) = moments(w);
                let (se_mean, se_var) = ((var / n).sqrt(), ((fourth - var * var) / n).sqrt());
                let at = format!("{name} layer {layer}: mean {mean:e}, variance {sample_var:e} against {var:e}");
                assert!(mean.abs() < 5.0 * se_mean && (sample_var - var).abs() < 5.0 * se_var, "{at}");
                if layer == 2 {
                    // Within the bound of one head's fan out, and reaching past the bound that
                    // counting both heads' outputs would give.
                    let largest = w.iter().map(|&x| (x as f64).abs()).fold(0.0, f64::max);
                    let both_heads = (6.0 / (fan_in + out)).sqrt();
                    assert!(largest <= bound_sq.sqrt() && (cfg.heads == 1 || largest > both_heads), "{at}");
                }
                assert!(pooled[2 * layer + 1].iter().all(|&b| b == 0.0), "{name} layer {layer}: biases start at zero");
            }
        }
    }

    #[test]
    fn uniform_weights_are_pytorchs_linear_default() {
        let be = CpuBackend::<f32>::new();
        let cfg = MlpConfig::two_hidden(200, 300, 40, 1);
        // PyTorch's default: U(±1/√in) for weights and biases alike.
        let uniform = cfg.init(&be, Init::Uniform, &Seeds::From(5), 1, 0);
        let u: Vec<Vec<f32>> = uniform.params.iter().map(|t| be.download(t)).collect();
        for (i, fan_in) in [(0, 200.0f64), (1, 200.0), (2, 300.0), (3, 300.0), (4, 300.0), (5, 300.0)] {
            let bound = 1.0 / fan_in.sqrt();
            assert!(u[i].iter().all(|&w| (w as f64).abs() <= bound), "parameter {i}");
        }
        let (_, var) = moments(&u[2]);
        assert!((var / (1.0 / 300.0 / 3.0) - 1.0).abs() < 0.03, "{var}");
    }
}
