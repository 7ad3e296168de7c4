//! Soft Actor-Critic with the DIAYN skill discriminator.
//!
//! Read top to bottom: the batch, the networks, then one gradient update (the settings are in
//! `settings.rs`, the skills in play in `skills.rs`). Equations follow
//! Haarnoja et al. 2018 (SAC) and Eysenbach et al. 2018 (DIAYN):
//!
//! - pseudo-reward `r = log q(z|s') − log p(z)`, computed when a batch is sampled, so every
//!   transition is scored by the current discriminator and the current `n`;
//! - critic target `y = r + γ(1 − d)(min_i Q'_i(s', a') − α log π(a'|s'))`, `a' ~ π(·|s')`;
//! - actor loss `mean(α log π(a|s) − min_i Q_i(s, a))`, `a ~ π(·|s)` reparameterised;
//! - discriminator loss: cross-entropy of `q(·|s')` (or `q(·|s)`) against the episode's skill
//!   `z`.
//!
//! Under the SAC v1 learner (`--learner sac-v1`, Haarnoja et al. 2018a, the paper's published
//! code) a state-value network V and its Polyak-averaged copy V' replace the target critics:
//!
//! - value target `min_i Q_i(s, ã) − α log π(ã|s)`, `ã ~ π(·|s)`, and loss `mean (V(s) − ·)²`;
//! - critic target `y = r + γ(1 − d) V'(s')`;
//! - every gradient of the update taken at the networks as they were before its first step.
//!
//! Networks take `observation ‖ one-hot(z)` (the actor) and `observation ‖ one-hot(z) ‖ action`
//! (the critics); the discriminator sees the environment observation only.

use super::features;
use super::nets::{Adam, Mlp, MlpCache, MlpConfig};
use super::{AgentConfig, DiscInput, Learner, Skills};
use crate::backend::{Backend, Pick};
use crate::rng::{AxisKey, Stream};

/// One sampled batch, every tensor `[P, B, ·]`.
pub struct Batch<T> {
    /// s.
    pub obs: T,
    /// a, in [-1, 1].
    pub action: T,
    /// s'.
    pub next_obs: T,
    /// The skill index z, one column.
    pub skill: T,
    /// 1 where the episode terminated at s' (not on truncation).
    pub done: T,
    /// The environment's reward, for an agent that learns from it (a fine-tune's).
    pub reward: Option<T>,
}

/// The losses of one update, each `[P, 1, 1]` on the device (read back only when logged), and
/// the skill counts it ran with.
pub struct UpdateStats<T> {
    /// Both critics' summed MSE.
    pub critic_loss: T,
    /// The actor's loss.
    pub actor_loss: T,
    /// The discriminator's cross-entropy.
    pub disc_loss: T,
    /// Each run's mean over the batch of the pseudo-rewards at s' that the critics' target
    /// used, `[P, 1, 1]` (the published Diverse1 sums each update's batch of them).
    pub reward_mean: T,
}

// ---- networks ----------------------------------------------------------------------------------

/// The actor, the twin critics and their targets, the discriminator, and their optimisers.
pub struct Agent<B: Backend> {
    /// Settings.
    pub cfg: AgentConfig,
    /// π(a | s, z): outputs means and log σ of a tanh-squashed Gaussian.
    pub actor: Mlp<B>,
    /// Q_1 and Q_2 as one network with 2P runs.
    pub critic: Mlp<B>,
    /// Polyak-averaged copy of the critics (SAC v2).
    pub critic_target: Option<Mlp<B>>,
    /// The state value V, its Polyak-averaged copy and its optimiser (SAC v1).
    pub value: Option<StateValue<B>>,
    /// q(z | s) logits over `max_skills` outputs.
    pub disc: Mlp<B>,
    /// Optimiser state of the actor.
    pub actor_opt: Adam<B>,
    /// Optimiser state of the critics.
    pub critic_opt: Adam<B>,
    /// Optimiser state of the discriminator.
    pub disc_opt: Adam<B>,
    /// log α, `[P, 1, 1]`.
    pub log_alpha: B::Tensor,
    /// Optimiser state of log α.
    pub alpha_opt: Adam<B>,
    /// Updates done so far; positions the update noise and replay indices.
    pub updates: u64,
}

impl<B: Backend> Agent<B> {
    /// Fresh networks for `cfg`, weights drawn from `cfg.seed`.
    pub fn new(be: &B, cfg: AgentConfig) -> Self {
        let (o, a, k, h, p) = (cfg.obs_dim, cfg.act_dim, cfg.max_skills, cfg.hidden, cfg.runs);
        // Run p of P draws from its own seed, so P runs side by side are P one-run agents.
        // The means and log σ, each a head of its own (two layers in the published code).
        let actor_cfg = MlpConfig::two_hidden(o + k, h, 2 * a, p).with_heads(2);
        let critic_cfg = MlpConfig::two_hidden(o + k + a, h, 1, 2 * p);
        let disc_cfg = MlpConfig::two_hidden(cfg.disc_width(), h, k, p);
        let seeds = cfg.seeds();
        let init = cfg.init;
        let actor = actor_cfg.init(be, init, &seeds, p, 0);
        let critic = critic_cfg.init(be, init, &seeds, p, actor_cfg.param_count(p));
        let drawn = actor_cfg.param_count(p) + critic_cfg.param_count(p);
        let disc = disc_cfg.init(be, init, &seeds, p, drawn);
        // V's weights follow the discriminator's in the init stream (its copy starts equal).
        let value = (cfg.learner == Learner::SacV1).then(|| {
            let value_cfg = MlpConfig::two_hidden(o + k, h, 1, p);
            let net = value_cfg.init(be, init, &seeds, p, drawn + disc_cfg.param_count(p));
            StateValue { opt: Adam::new(be, &net.params, cfg.lr), target: net.duplicate(be), net }
        });
        let critic_target = (cfg.learner == Learner::SacV2).then(|| critic.duplicate(be));
        let log_alpha = be.upload(&vec![cfg.alpha.ln(); p], [p, 1, 1]);
        Self {
            actor_opt: Adam::new(be, &actor.params, cfg.lr),
            critic_opt: Adam::new(be, &critic.params, cfg.lr),
            disc_opt: Adam::new(be, &disc.params, cfg.lr),
            alpha_opt: Adam::new(be, std::slice::from_ref(&log_alpha), cfg.lr),
            critic_target,
            value,
            actor,
            critic,
            disc,
            log_alpha,
            updates: 0,
            cfg,
        }
    }

    /// `observation ‖ one-hot(z)`.
    pub fn actor_input(&self, be: &B, obs: &B::Tensor, skill: &B::Tensor) -> B::Tensor {
        be.concat_one_hot(&[obs], skill, self.cfg.max_skills)
    }

    /// Sampled actions for `obs` under `skill`, with noise at `noise_offset` of `stream`.
    pub fn act(&self, be: &B, obs: &B::Tensor, skill: &B::Tensor, stream: Stream, noise_offset: u64) -> B::Tensor {
        let head = self.actor.forward(be, &self.actor_input(be, obs, skill));
        let [p, rows, _] = be.shape(&head);
        let eps = be.normal(&AxisKey::new(self.cfg.seeds(), stream), noise_offset, [p, rows, self.cfg.act_dim]);
        be.tanh_gaussian(&head, &eps).0
    }

    /// Mean actions `tanh(μ)` for `obs` under `skill` (evaluation).
    pub fn act_mean(&self, be: &B, obs: &B::Tensor, skill: &B::Tensor) -> B::Tensor {
        be.tanh_mean(&self.actor.forward(be, &self.actor_input(be, obs, skill)))
    }

    /// `log q(z|s)` and whether the discriminator's best guess is `z`, for a batch of states.
    pub fn discriminate(
        &self,
        be: &B,
        obs: &B::Tensor,
        skill: &B::Tensor,
        skills: &Skills<B::Tensor>,
    ) -> (B::Tensor, B::Tensor) {
        let features = features::select(be, obs, &self.cfg.disc_columns);
        let logits = self.disc.forward(be, features.as_ref().unwrap_or(obs));
        be.log_softmax_pick(&logits, skill, &skills.table, Pick::LogQ)
    }

    /// The discriminator's forward pass on states `obs`, cached for its backward: on the chosen
    /// columns where `--disc-features` chose some.
    fn disc_forward_cached(&self, be: &B, obs: &B::Tensor) -> (B::Tensor, MlpCache<B::Tensor>) {
        disc_forward_cached_of(&self.disc, &self.cfg, be, obs)
    }

    // ---- one update ----------------------------------------------------------------------------

    /// One gradient update of the critics, the actor, α (if tuned) and the discriminator, then
    /// the target critics.
    pub fn update(&mut self, be: &B, batch: &Batch<B::Tensor>, skills: &Skills<B::Tensor>) -> UpdateStats<B::Tensor> {
        let noise = self.update_noise(be, batch);
        self.update_with_noise(be, batch, skills, &noise)
    }

    /// [`Agent::update`] with the reparameterisation noise given (`[2P, B, |A|]`, as
    /// [`Agent::update_noise`] draws it), to repeat an update another implementation made.
    pub fn update_with_noise(
        &mut self,
        be: &B,
        batch: &Batch<B::Tensor>,
        skills: &Skills<B::Tensor>,
        noise: &B::Tensor,
    ) -> UpdateStats<B::Tensor> {
        let inputs = self.inputs(be, batch);

        // DIAYN pseudo-reward, scored by the current discriminator and the current n; a
        // fine-tune learns from the environment's reward and leaves the discriminator be.
        let scored = (!self.cfg.task_reward).then(|| self.pseudo_reward(be, batch, skills));
        let reward = match &scored {
            Some(scored) => &scored.reward,
            None => batch.reward.as_ref().expect("a fine-tune's batches hold the environment's reward"),
        };

        // The discriminator learns from s' (whose forward pass scored the reward) or from s, and
        // nothing after its step reads it: the step runs beside the actor's forward pass, each on
        // a core of its own where the backend has two.
        let (actor, cfg) = (&self.actor, &self.cfg);
        let (disc, disc_opt) = (&mut self.disc, &mut self.disc_opt);
        let disc_step = || {
            let scored = scored.as_ref()?;
            let (loss, grads) = match cfg.disc_input {
                DiscInput::Next => disc_grads_of(disc, be, batch, &scored.logits, &scored.cache, skills),
                DiscInput::Current => {
                    let (logits, cache) = disc_forward_cached_of(disc, cfg, be, &batch.obs);
                    disc_grads_of(disc, be, batch, &logits, &cache, skills)
                }
            };
            disc_opt.step(be, &mut disc.params, &grads);
            Some(loss)
        };
        let actor_pass = || actor_pass_of(actor, cfg, be, &inputs, noise);
        let (disc_loss, pass) = be.fork(disc_step, actor_pass);
        let actor_learns = self.updates >= self.cfg.actor_delay;

        let (critic_loss, actor_loss) = match self.cfg.learner {
            Learner::SacV2 => {
                let (critic_loss, grads) = self.critic_grads(be, batch, &inputs, &pass, reward);
                self.critic_opt.step(be, &mut self.critic.params, &grads);
                let actor = self.actor_grads(be, &inputs, &pass);
                if actor_learns {
                    self.actor_opt.step(be, &mut self.actor.params, &actor.grads);
                }
                (critic_loss, actor.loss)
            }
            Learner::SacV1 => self.value_learner_step(be, batch, &inputs, &pass, reward),
        };

        // Temperature: drive the policy's entropy towards −|A| (SAC v2, Haarnoja et al. 2018b).
        if self.cfg.auto_alpha && actor_learns {
            let grad = be.alpha_grad(&pass.logp, -(self.cfg.act_dim as f32));
            self.alpha_opt.step(be, std::slice::from_mut(&mut self.log_alpha), &[grad]);
        }

        let reward_mean = be.mean(reward);
        let disc_loss = disc_loss.unwrap_or_else(|| be.zeros(be.shape(&reward_mean)));

        // Target networks follow slowly.
        let tau = self.cfg.tau;
        if let Some(target) = &mut self.critic_target {
            target.polyak_towards(be, &self.critic, tau);
        }
        if let Some(value) = &mut self.value {
            value.target.polyak_towards(be, &value.net, tau);
        }
        self.updates += 1;
        UpdateStats { critic_loss, actor_loss, disc_loss, reward_mean }
    }

    /// The SAC v1 steps of the actor, V and the critics, each gradient taken before any of them
    /// steps: the actor's loss and V's target read the critics at ã ~ π(·|s) as they were, and
    /// the critics learn towards `r + γ(1 − d) V'(s')`. Returns the critics' and the actor's
    /// losses.
    fn value_learner_step(
        &mut self,
        be: &B,
        batch: &Batch<B::Tensor>,
        inputs: &Inputs<B::Tensor>,
        pass: &ActorPass<B::Tensor>,
        reward: &B::Tensor,
    ) -> (B::Tensor, B::Tensor) {
        let actor = self.actor_grads(be, inputs, pass);
        let (_, value_grads) = self.value_grads(be, inputs, pass, &actor.q_pi);
        let v_next = self.state_value().target.forward(be, &inputs.s_next);
        let target = be.value_target(reward, &batch.done, &v_next, self.cfg.gamma);
        let (critic_loss, critic_grads) = self.critic_grads_towards(be, batch, inputs, &target);

        if self.updates >= self.cfg.actor_delay {
            self.actor_opt.step(be, &mut self.actor.params, &actor.grads);
        }
        let value = self.value.as_mut().expect("the SAC v1 learner has a state value");
        value.opt.step(be, &mut value.net.params, &value_grads);
        self.critic_opt.step(be, &mut self.critic.params, &critic_grads);
        (critic_loss, actor.loss)
    }

    /// This update's reparameterisation noise, `[2P, B, |A|]`: runs `0..P` for a' at s', runs
    /// `P..2P` for a at s, at positions no other update uses.
    pub fn update_noise(&self, be: &B, batch: &Batch<B::Tensor>) -> B::Tensor {
        let [p, rows, _] = be.shape(&batch.obs);
        // Positions per run: each run's stream is its own (see RandomOps::normal).
        let per_draw = (rows * self.cfg.act_dim) as u64;
        let key = AxisKey::new(self.cfg.seeds(), Stream::UpdateNoise);
        be.normal_pair(&key, self.updates * 2 * per_draw, [p, rows, self.cfg.act_dim])
    }

    /// The networks' inputs `s' ‖ one-hot(z)` and `s ‖ one-hot(z)`, stacked and apart.
    pub fn inputs(&self, be: &B, batch: &Batch<B::Tensor>) -> Inputs<B::Tensor> {
        let stacked = be.concat_one_hot(&[&batch.next_obs, &batch.obs], &batch.skill, self.cfg.max_skills);
        let p = be.shape(&batch.obs)[0];
        Inputs { s_next: be.runs(&stacked, 0, p), s: be.runs(&stacked, p, p), stacked }
    }

    /// The actor at s' and at s in one forward pass over the stacked inputs (its parameters are
    /// the same for both until its own step), with `noise` from [`Agent::update_noise`]; at s
    /// alone under SAC v1, whose target reads no action at s'.
    pub fn actor_pass(&self, be: &B, inputs: &Inputs<B::Tensor>, noise: &B::Tensor) -> ActorPass<B::Tensor> {
        actor_pass_of(&self.actor, &self.cfg, be, inputs, noise)
    }

    /// `r = log q(z|s') − log p(z)` with p(z) = 1/n. The discriminator is trained on s' as
    /// well, so this forward pass also serves its update.
    pub fn pseudo_reward(&self, be: &B, batch: &Batch<B::Tensor>, skills: &Skills<B::Tensor>) -> Scored<B> {
        let (logits, cache) = self.disc_forward_cached(be, &batch.next_obs);
        let (reward, _) = be.log_softmax_pick(&logits, &batch.skill, &skills.table, Pick::PseudoReward);
        Scored { reward, logits, cache }
    }

    /// The critics' loss `Σ_i mean (Q_i(s, a) − y)²` and its gradient, with the soft Bellman
    /// target y from the target critics at a' ~ π(·|s') (SAC v2).
    pub fn critic_grads(
        &self,
        be: &B,
        batch: &Batch<B::Tensor>,
        inputs: &Inputs<B::Tensor>,
        pass: &ActorPass<B::Tensor>,
        reward: &B::Tensor,
    ) -> (B::Tensor, Vec<B::Tensor>) {
        let target_critics = self.critic_target.as_ref().expect("the SAC v2 learner has target critics");
        let next = pass.next.as_ref().expect("the SAC v2 learner's pass draws a' at s'");
        let q_next = target_critics.forward(be, &be.concat_cols_repeated(&[&inputs.s_next, &next.a], 2));
        let target = be.soft_target(reward, &batch.done, &q_next, &next.logp, &self.log_alpha, self.cfg.gamma);
        self.critic_grads_towards(be, batch, inputs, &target)
    }

    /// The critics' loss `Σ_i mean (Q_i(s, a) − y)²` towards `target` y, and its gradient.
    pub fn critic_grads_towards(
        &self,
        be: &B,
        batch: &Batch<B::Tensor>,
        inputs: &Inputs<B::Tensor>,
        target: &B::Tensor,
    ) -> (B::Tensor, Vec<B::Tensor>) {
        let x = be.concat_cols_repeated(&[&inputs.s, &batch.action], 2);
        let (q, cache) = self.critic.forward_cached(be, &x);
        let (loss, dq) = be.mse(&q, target);
        (loss, self.critic.param_grads(be, &cache, &dq))
    }

    /// The SAC v1 state value's loss `mean (V(s) − y_V)²` with `y_V = min_i Q_i(s, ã) − α log π(ã|s)`
    /// from the critics' values `q_pi` at the actor's actions ã of `pass`, and its gradient.
    pub fn value_grads(
        &self,
        be: &B,
        inputs: &Inputs<B::Tensor>,
        pass: &ActorPass<B::Tensor>,
        q_pi: &B::Tensor,
    ) -> (B::Tensor, Vec<B::Tensor>) {
        let value = self.state_value();
        let target = be.soft_value(q_pi, &pass.logp, &self.log_alpha);
        let (v, cache) = value.net.forward_cached(be, &inputs.s);
        let (loss, dv) = be.mse(&v, &target);
        (loss, value.net.param_grads(be, &cache, &dv))
    }

    /// The state value (SAC v1).
    fn state_value(&self) -> &StateValue<B> {
        self.value.as_ref().expect("the SAC v1 learner has a state value")
    }

    /// The actor's loss `mean(α log π(a|s) − min_i Q_i(s, a))` at a = tanh(μ + σ·eps) from
    /// `pass`, and its gradient. Only the critics' input gradient is computed, not their
    /// weights'.
    pub fn actor_grads(
        &self,
        be: &B,
        inputs: &Inputs<B::Tensor>,
        pass: &ActorPass<B::Tensor>,
    ) -> ActorGrads<B::Tensor> {
        let (q_pi, critic_cache) = self.critic.forward_cached(be, &be.concat_cols_repeated(&[&inputs.s, &pass.a], 2));
        let (loss, d_logp, dq) = be.actor_loss(&pass.logp, &q_pi, &self.log_alpha);
        // dL/da: both critics' input gradients summed, at the action's columns.
        let dx = self.critic.input_grad(be, &critic_cache, &dq);
        let action_cols = self.cfg.obs_dim + self.cfg.max_skills;
        let d_action = be.sum_runs_cols(&dx, 2, action_cols, self.cfg.act_dim);
        let d_head = be.tanh_gaussian_backward(pass.cache.output(), &pass.eps, &d_action, &d_logp);
        ActorGrads { loss, grads: self.actor.param_grads(be, &pass.cache, &d_head), q_pi }
    }

    /// The discriminator's cross-entropy of q(·|x) against z over the softmax's skills, and its
    /// gradient, from its forward pass at x (`logits`, `cache`: s' from
    /// [`Agent::pseudo_reward`], or s).
    pub fn disc_grads(
        &self,
        be: &B,
        batch: &Batch<B::Tensor>,
        logits: &B::Tensor,
        cache: &MlpCache<B::Tensor>,
        skills: &Skills<B::Tensor>,
    ) -> (B::Tensor, Vec<B::Tensor>) {
        disc_grads_of(&self.disc, be, batch, logits, cache, skills)
    }
}

/// [`Agent::actor_pass`] of `actor` under `cfg`.
fn actor_pass_of<B: Backend>(
    actor: &Mlp<B>,
    cfg: &AgentConfig,
    be: &B,
    inputs: &Inputs<B::Tensor>,
    noise: &B::Tensor,
) -> ActorPass<B::Tensor> {
    let p = be.shape(&inputs.s)[0];
    let (at_next, at_s) = (|t: &B::Tensor| be.runs(t, 0, p), |t: &B::Tensor| be.runs(t, p, p));
    if cfg.learner == Learner::SacV1 {
        let (head, cache) = actor.forward_cached(be, &inputs.s);
        let eps = at_s(noise);
        let (a, logp) = be.tanh_gaussian(&head, &eps);
        return ActorPass { next: None, a, logp, eps, cache };
    }
    let (head, cache) = actor.forward_cached(be, &inputs.stacked);
    let (a, logp) = be.tanh_gaussian(&head, noise);
    ActorPass {
        next: Some(NextAction { a: at_next(&a), logp: at_next(&logp) }),
        a: at_s(&a),
        logp: at_s(&logp),
        eps: at_s(noise),
        cache: cache.map(at_s),
    }
}

/// [`Agent::disc_forward_cached`] of `disc` under `cfg`.
fn disc_forward_cached_of<B: Backend>(
    disc: &Mlp<B>,
    cfg: &AgentConfig,
    be: &B,
    obs: &B::Tensor,
) -> (B::Tensor, MlpCache<B::Tensor>) {
    let features = features::select(be, obs, &cfg.disc_columns);
    disc.forward_cached(be, features.as_ref().unwrap_or(obs))
}

/// [`Agent::disc_grads`] of `disc`.
fn disc_grads_of<B: Backend>(
    disc: &Mlp<B>,
    be: &B,
    batch: &Batch<B::Tensor>,
    logits: &B::Tensor,
    cache: &MlpCache<B::Tensor>,
    skills: &Skills<B::Tensor>,
) -> (B::Tensor, Vec<B::Tensor>) {
    let (loss, d_logits) = be.softmax_cross_entropy(logits, &batch.skill, &skills.table);
    (loss, disc.param_grads(be, cache, &d_logits))
}

/// The SAC v1 learner's state value `V(s ‖ one-hot(z))`, its Polyak-averaged copy V' (the
/// critics' target reads V'(s')) and its optimiser.
pub struct StateValue<B: Backend> {
    /// V.
    pub net: Mlp<B>,
    /// V'.
    pub target: Mlp<B>,
    /// V's optimiser state.
    pub opt: Adam<B>,
}

/// The actor's and critics' inputs for a batch.
pub struct Inputs<T> {
    /// `s' ‖ one-hot(z)` at runs `0..P` and `s ‖ one-hot(z)` at runs `P..2P`.
    pub stacked: T,
    /// `s ‖ one-hot(z)`.
    pub s: T,
    /// `s' ‖ one-hot(z)`.
    pub s_next: T,
}

/// The actor's pass over an update's stacked inputs, split by state.
pub struct ActorPass<T> {
    /// a' ~ π(·|s') for the critics' target (SAC v2).
    pub next: Option<NextAction<T>>,
    /// a ~ π(·|s), for the actor's loss.
    pub a: T,
    /// log π(a|s).
    pub logp: T,
    /// The noise that drew a (for the actor's backward, as is the next).
    pub eps: T,
    /// The actor's forward pass at s, its output the policy head.
    pub cache: MlpCache<T>,
}

/// The actor's action at s' and its log-probability.
pub struct NextAction<T> {
    /// a' ~ π(·|s').
    pub a: T,
    /// log π(a'|s').
    pub logp: T,
}

/// The actor's loss and gradient.
pub struct ActorGrads<T> {
    /// The loss, `[P, 1, 1]`.
    pub loss: T,
    /// Its gradient, one tensor per parameter.
    pub grads: Vec<T>,
    /// Both critics' values at the actor's actions, `Q_i(s, a)`, `[2P, B, 1]`.
    pub q_pi: T,
}

/// A batch scored by the discriminator.
pub struct Scored<B: Backend> {
    /// The pseudo-reward of each transition, `[P, B, 1]`.
    pub reward: B::Tensor,
    /// q(·|s') logits.
    pub logits: B::Tensor,
    /// The discriminator's forward pass, for its backward.
    pub cache: MlpCache<B::Tensor>,
}
