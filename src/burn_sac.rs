//! The same SAC + DIAYN update written with burn 0.22, the framework a Rust user would reach
//! for instead of this project's backends: `burn::nn::Linear` layers, autodiff for every
//! gradient, `burn::optim::Adam` for every step. It exists to be compared against: its gradients
//! against ours on the same weights and batch (`tests/burn.rs`), its speed on burn's ndarray and
//! wgpu backends beside ours (`cargo bench --features burn -- burn`).
//!
//! The update follows [`crate::algo::sac_diayn::Agent::update`] step for step: pseudo-reward
//! from the discriminator on s', critics towards the soft Bellman target of the target critics,
//! the actor against the freshly stepped critics, the discriminator's cross-entropy on s', then
//! Polyak averaging of the targets. α is fixed.

use burn::module::{Module, Param};
use burn::nn::Linear;
use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer};
use burn::tensor::Gradients;
use burn::tensor::{activation, Device, Int, Tensor, TensorData};

use crate::algo::nets::Mlp;
use crate::algo::{Agent, AgentConfig, Batch, SkillCount};
use crate::backend::Backend;

use crate::backend::{LOG_STD_MAX, LOG_STD_MIN};

/// An MLP with ReLU between its layers.
#[derive(Module, Debug)]
pub struct BurnMlp {
    layers: Vec<Linear>,
}

impl BurnMlp {
    /// Layers from `[weight (in×out, row-major), bias]` pairs, the layout of this project's
    /// networks.
    pub fn from_params(params: &[(Vec<f32>, [usize; 2])], device: &Device) -> Self {
        let layers = params
            .chunks(2)
            .map(|wb| {
                let (w, [i, o]) = &wb[0];
                let (b, _) = &wb[1];
                Linear {
                    weight: Param::from_data(TensorData::new(w.clone(), [*i, *o]), device),
                    bias: Some(Param::from_data(TensorData::new(b.clone(), [*o]), device)),
                }
            })
            .collect();
        Self { layers }
    }

    /// The network's output for a batch of rows.
    pub fn forward(&self, x: Tensor<2>) -> Tensor<2> {
        let last = self.layers.len() - 1;
        self.layers.iter().enumerate().fold(x, |h, (l, layer)| {
            let y = layer.forward(h);
            if l < last {
                activation::relu(y)
            } else {
                y
            }
        })
    }

    /// Every parameter's gradient in `grads`, flattened, in the order of
    /// [`BurnMlp::from_params`] (weight then bias per layer); zeros where none reached it.
    pub fn gradients(&self, grads: &Gradients) -> Vec<Vec<f32>> {
        let read = |g: Option<TensorData>, len: usize| g.map_or_else(|| vec![0.0; len], host);
        self.layers
            .iter()
            .flat_map(|l| {
                let (w, b) = (l.weight.val(), bias(l));
                let (wn, bn) = (w.shape().num_elements(), b.shape().num_elements());
                [read(w.grad(grads).map(Tensor::into_data), wn), read(b.grad(grads).map(Tensor::into_data), bn)]
            })
            .collect()
    }

    /// Every parameter's value, flattened, in the order of [`BurnMlp::from_params`].
    pub fn weights(&self) -> Vec<Vec<f32>> {
        self.layers.iter().flat_map(|l| [host(l.weight.val().into_data()), host(bias(l).into_data())]).collect()
    }

    /// `self ← (1 − τ)·self + τ·source`, parameter by parameter.
    fn polyak_towards(self, source: &BurnMlp, tau: f32) -> Self {
        fn mix<const D: usize>(t: Tensor<D>, s: Tensor<D>, tau: f32) -> Tensor<D> {
            t.mul_scalar(1.0 - tau).add(s.mul_scalar(tau))
        }
        let layers = self
            .layers
            .into_iter()
            .zip(&source.layers)
            .map(|(t, s)| {
                let (tb, sb) = (bias(&t), bias(s));
                Linear {
                    weight: Param::from_tensor(mix(t.weight.val(), s.weight.val(), tau)),
                    bias: Some(Param::from_tensor(mix(tb, sb, tau))),
                }
            })
            .collect();
        Self { layers }
    }
}

/// A layer's bias (every layer here has one).
fn bias(layer: &Linear) -> Tensor<1> {
    layer.bias.as_ref().expect("layers have biases").val()
}

/// A tensor's values on the host, flattened.
fn host(data: TensorData) -> Vec<f32> {
    data.try_to_vec::<f32>().expect("f32 values")
}

/// The twin critics, one module so one optimiser steps both (as `torch.optim.Adam` over
/// `q1.parameters() + q2.parameters()`).
#[derive(Module, Debug)]
pub struct Twin {
    /// Q_1.
    pub q1: BurnMlp,
    /// Q_2.
    pub q2: BurnMlp,
}

impl Twin {
    /// `min(Q_1(x), Q_2(x))` and both values.
    fn min(&self, x: Tensor<2>) -> (Tensor<2>, Tensor<2>, Tensor<2>) {
        let (a, b) = (self.q1.forward(x.clone()), self.q2.forward(x));
        (a.clone().min_pair(b.clone()), a, b)
    }
}

/// The weights of run `copy` of `copies` in one of this project's networks (its run axis holds
/// `copies` networks side by side), as [`BurnMlp::from_params`] takes them.
pub fn weights_of<B: Backend>(be: &B, net: &Mlp<B>, copy: usize, copies: usize) -> Vec<(Vec<f32>, [usize; 2])> {
    net.params.iter().map(|t| run_of(be, t, copy, copies)).collect()
}

/// Run `copy` of the `copies` runs of tensor `t`, with its rows and columns.
pub fn run_of<B: Backend>(be: &B, t: &B::Tensor, copy: usize, copies: usize) -> (Vec<f32>, [usize; 2]) {
    let [p, rows, cols] = be.shape(t);
    assert_eq!(p, copies, "one run per copy");
    let n = rows * cols;
    (be.download(t)[copy * n..(copy + 1) * n].to_vec(), [rows, cols])
}

/// One batch on a burn device.
pub struct BurnBatch {
    /// s, `[B, obs]`.
    pub obs: Tensor<2>,
    /// a, `[B, act]`.
    pub action: Tensor<2>,
    /// s', `[B, obs]`.
    pub next_obs: Tensor<2>,
    /// z, `[B, 1]`.
    pub skill: Tensor<2, Int>,
    /// 1 where s' ended the episode, `[B, 1]`.
    pub done: Tensor<2>,
    /// Reparameterisation noise for a' at s' and for a at s, each `[B, act]`.
    pub eps: [Tensor<2>; 2],
}

impl BurnBatch {
    /// A copy of one of this project's one-run batches and the noise of its update (both draws
    /// stacked, as `Agent::update_noise` makes them).
    pub fn from_batch<B: Backend>(be: &B, batch: &Batch<B::Tensor>, eps: &B::Tensor, device: &Device) -> Self {
        let d = |t: &B::Tensor| be.download(t);
        let skill: Vec<u32> = d(&batch.skill).iter().map(|&z| z as u32).collect();
        let eps = d(eps);
        let (e0, e1) = eps.split_at(eps.len() / 2);
        Self::new(device, &d(&batch.obs), &d(&batch.action), &d(&batch.next_obs), &skill, &d(&batch.done), [e0, e1])
    }

    /// A batch from host rows (`skill` as indices).
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        device: &Device,
        obs: &[f32],
        action: &[f32],
        next_obs: &[f32],
        skill: &[u32],
        done: &[f32],
        eps: [&[f32]; 2],
    ) -> Self {
        let rows = skill.len();
        let t = |v: &[f32]| Tensor::from_data(TensorData::new(v.to_vec(), [rows, v.len() / rows]), device);
        let z: Vec<i64> = skill.iter().map(|&s| s as i64).collect();
        Self {
            obs: t(obs),
            action: t(action),
            next_obs: t(next_obs),
            skill: Tensor::from_data(TensorData::new(z, [rows, 1]), device),
            done: t(done),
            eps: [t(eps[0]), t(eps[1])],
        }
    }
}

/// The actor, critics, targets, discriminator and their optimisers, on one burn device.
pub struct BurnAgent {
    /// Sizes and hyperparameters (the project's own).
    pub cfg: AgentConfig,
    /// π(a | s, z).
    pub actor: BurnMlp,
    /// Q_1 and Q_2.
    pub critic: Twin,
    /// Their Polyak-averaged copies (no autodiff).
    pub critic_target: Twin,
    /// q(z | s).
    pub disc: BurnMlp,
    actor_opt: ModuleOptimizer,
    critic_opt: ModuleOptimizer,
    disc_opt: ModuleOptimizer,
    /// The autodiff device everything lives on; batches must be made on it.
    pub device: Device,
}

/// The losses of one update, on the device until read.
pub struct BurnLosses {
    /// Both critics' summed MSE.
    pub critic: Tensor<1>,
    /// The actor's loss.
    pub actor: Tensor<1>,
    /// The discriminator's cross-entropy.
    pub disc: Tensor<1>,
}

impl BurnAgent {
    /// An agent holding a copy of a one-run agent's weights.
    pub fn from_agent<B: Backend>(be: &B, agent: &Agent<B>, device: &Device) -> Self {
        assert_eq!(agent.cfg.runs, 1, "burn's agent is one run");
        let nets = [
            weights_of(be, &agent.actor, 0, 1),
            weights_of(be, &agent.critic, 0, 2),
            weights_of(be, &agent.critic, 1, 2),
            weights_of(be, &agent.disc, 0, 1),
        ];
        Self::new(agent.cfg.clone(), [&nets[0], &nets[1], &nets[2], &nets[3]], device)
    }

    /// An agent whose networks hold the given weights (actor, the two critics, discriminator,
    /// each as [`BurnMlp::from_params`] takes them), on an autodiff `device`.
    pub fn new(cfg: AgentConfig, nets: [&[(Vec<f32>, [usize; 2])]; 4], device: &Device) -> Self {
        let device = device.clone().autodiff();
        let critic = Twin { q1: BurnMlp::from_params(nets[1], &device), q2: BurnMlp::from_params(nets[2], &device) };
        let adam = || AdamConfig::new().with_epsilon(1e-8).init();
        Self {
            actor: BurnMlp::from_params(nets[0], &device),
            critic_target: critic.valid(),
            critic,
            disc: BurnMlp::from_params(nets[3], &device),
            actor_opt: adam(),
            critic_opt: adam(),
            disc_opt: adam(),
            cfg,
            device,
        }
    }

    /// `s ‖ one-hot(z)`.
    fn with_skill(&self, obs: Tensor<2>, skill: &Tensor<2, Int>) -> Tensor<2> {
        let z: Tensor<2> = skill.clone().squeeze_dim::<1>(1).one_hot::<2>(self.cfg.max_skills).float();
        Tensor::cat(vec![obs, z], 1)
    }

    /// A reparameterised sample of the tanh-Gaussian policy and its log-probability (the tanh
    /// change of variables of the SAC paper's appendix C, with its 1e-6).
    fn sample(&self, input: Tensor<2>, eps: Tensor<2>) -> (Tensor<2>, Tensor<2>) {
        let act = self.cfg.act_dim;
        let head = self.actor.forward(input);
        let mean = head.clone().narrow(1, 0, act);
        let log_std = head.narrow(1, act, act).clamp(LOG_STD_MIN as f32, LOG_STD_MAX as f32);
        let a = mean.add(log_std.clone().exp().mul(eps.clone())).tanh();
        let half_log_2pi = 0.5 * (2.0 * std::f32::consts::PI).ln();
        let gauss = eps.square().mul_scalar(-0.5).sub(log_std).sub_scalar(half_log_2pi);
        let squash = a.clone().square().neg().add_scalar(1.0 + 1e-6).log();
        (a, gauss.sub(squash).sum_dim(1))
    }

    /// `log q(z|s') − log p(z)` over the softmax's skills, without gradient.
    pub fn pseudo_reward(&self, batch: &BurnBatch, skills: SkillCount) -> Tensor<2> {
        let logits = self.disc.valid().forward(batch.next_obs.clone().detach()).narrow(1, 0, skills.softmax);
        activation::log_softmax(logits, 1).gather(1, batch.skill.clone()).add_scalar((skills.active as f32).ln())
    }

    /// The critics' loss `Σ_i mean (Q_i(s, a) − y)²` with the soft Bellman target y.
    pub fn critic_loss(&self, batch: &BurnBatch, reward: Tensor<2>) -> Tensor<1> {
        let (alpha, gamma) = (self.cfg.alpha, self.cfg.gamma);
        let s_next = self.with_skill(batch.next_obs.clone(), &batch.skill);
        let (a_next, logp_next) = self.sample(s_next.clone(), batch.eps[0].clone());
        let (q_next, _, _) = self.critic_target.min(Tensor::cat(vec![s_next, a_next], 1).detach());
        let soft = q_next.sub(logp_next.mul_scalar(alpha).detach());
        let y = reward.add(batch.done.clone().neg().add_scalar(1.0).mul(soft).mul_scalar(gamma)).detach();
        let x = Tensor::cat(vec![self.with_skill(batch.obs.clone(), &batch.skill), batch.action.clone()], 1);
        let (_, q1, q2) = self.critic.min(x);
        q1.sub(y.clone()).square().mean().add(q2.sub(y).square().mean())
    }

    /// The actor's loss `mean(α log π(a|s) − min_i Q_i(s, a))`.
    pub fn actor_loss(&self, batch: &BurnBatch) -> Tensor<1> {
        let s = self.with_skill(batch.obs.clone(), &batch.skill);
        let (a, logp) = self.sample(s.clone(), batch.eps[1].clone());
        let (q, _, _) = self.critic.min(Tensor::cat(vec![s, a], 1));
        logp.mul_scalar(self.cfg.alpha).sub(q).mean()
    }

    /// The discriminator's cross-entropy of q(·|s') against z over the softmax's skills.
    pub fn disc_loss(&self, batch: &BurnBatch, skills: SkillCount) -> Tensor<1> {
        let logits = self.disc.forward(batch.next_obs.clone()).narrow(1, 0, skills.softmax);
        activation::log_softmax(logits, 1).gather(1, batch.skill.clone()).mean().neg()
    }

    /// One update of the critics, the actor and the discriminator, then the targets.
    pub fn update(&mut self, batch: &BurnBatch, skills: SkillCount) -> BurnLosses {
        let lr = self.cfg.lr as f64;
        let reward = self.pseudo_reward(batch, skills);

        // Modules are handles to shared tensors: cloning one to hand it to the optimiser is cheap.
        let critic = self.critic_loss(batch, reward);
        let grads = GradientsParams::from_grads(critic.backward(), &self.critic);
        self.critic = self.critic_opt.step(lr, self.critic.clone(), grads);

        // The critics' weights get gradients here too; only the actor's are used.
        let actor = self.actor_loss(batch);
        let grads = GradientsParams::from_grads(actor.backward(), &self.actor);
        self.actor = self.actor_opt.step(lr, self.actor.clone(), grads);

        let disc = self.disc_loss(batch, skills);
        let grads = GradientsParams::from_grads(disc.backward(), &self.disc);
        self.disc = self.disc_opt.step(lr, self.disc.clone(), grads);

        let (online, tau) = (self.critic.valid(), self.cfg.tau);
        let target = self.critic_target.clone();
        self.critic_target =
            Twin { q1: target.q1.polyak_towards(&online.q1, tau), q2: target.q2.polyak_towards(&online.q2, tau) };
        BurnLosses { critic: critic.detach(), actor: actor.detach(), disc: disc.detach() }
    }
}

impl BurnLosses {
    /// The three losses' values (a readback).
    pub fn read(self) -> [f32; 3] {
        [self.critic, self.actor, self.disc].map(|t| host(t.into_data())[0])
    }
}
