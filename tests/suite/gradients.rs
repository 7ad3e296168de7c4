//! Every explicit backward pass against central finite differences, in f64, on small random
//! networks; then the full critic, actor and discriminator losses the same way.

use iterdiayn_gpu::algo::{Agent, AgentConfig, Batch, DiscInput, Learner, SkillCount, Skills};
use iterdiayn_gpu::backend::cpu::CpuTensor;
use iterdiayn_gpu::backend::prelude::*;
use iterdiayn_gpu::backend::{linear_backward_alone, Activation, CpuBackend, InputGrad, Pick};

type Be = CpuBackend<f64>;
type T = CpuTensor<f64>;

const H: f64 = 1e-6;
/// Largest allowed |analytic − numeric| / max(1, |analytic|, |numeric|).
const TOL: f64 = 1e-6;

fn random(shape: [usize; 3], salt: u64, scale: f64) -> T {
    let n: usize = shape.iter().product();
    T { data: crate::common::normals(n, salt, 1.0).into_iter().map(|x| x as f64 * scale).collect(), shape }
}

fn total(t: &T) -> f64 {
    t.data.iter().sum()
}

/// Compare `analytic` with the central difference of `loss` in each element of `*x`.
fn check_grad(name: &str, x: &mut T, analytic: &T, mut loss: impl FnMut(&T) -> f64) {
    assert_eq!(x.shape, analytic.shape, "{name}: gradient shape");
    let mut worst = 0.0f64;
    for i in 0..x.data.len() {
        let orig = x.data[i];
        x.data[i] = orig + H;
        let up = loss(x);
        x.data[i] = orig - H;
        let down = loss(x);
        x.data[i] = orig;
        let numeric = (up - down) / (2.0 * H);
        let a = analytic.data[i];
        let err = (a - numeric).abs() / 1f64.max(a.abs()).max(numeric.abs());
        worst = worst.max(err);
        assert!(err < TOL, "{name}[{i}]: analytic {a} vs numeric {numeric}");
    }
    assert!(analytic.data.iter().any(|&g| g != 0.0), "{name}: gradient is all zero, nothing was checked");
    eprintln!("{name}: worst relative error {worst:.2e} over {} elements", x.data.len());
}

#[test]
fn linear_backward_matches_finite_differences() {
    let be = Be::new();
    for act in [Activation::Identity, Activation::Relu] {
        let (p, rows, inp, out) = (2, 5, 4, 3);
        let mut x = random([p, rows, inp], 1, 1.0);
        let mut w = random([p, inp, out], 2, 0.7);
        let mut b = random([p, 1, out], 3, 0.3);
        let weights = random([p, rows, out], 4, 1.0);
        // L = Σ weights ⊙ linear(x), so dL/dy = weights.
        let loss = |x: &T, w: &T, b: &T| {
            let y = be.linear(x, w, b, act);
            y.data.iter().zip(&weights.data).map(|(a, b)| a * b).sum::<f64>()
        };
        let y = be.linear(&x, &w, &b, act);
        let (dx, g) = linear_backward_alone(&be, &x, &w, &y, &weights, act, InputGrad::Computed);
        let dx = dx.unwrap();
        let (w0, b0) = (w.clone(), b.clone());
        check_grad(&format!("linear {act:?} dx"), &mut x, &dx, |x| loss(x, &w0, &b0));
        let x0 = x.clone();
        check_grad(&format!("linear {act:?} dW"), &mut w, &g.weight, |w| loss(&x0, w, &b0));
        let w0 = w.clone();
        check_grad(&format!("linear {act:?} db"), &mut b, &g.bias, |b| loss(&x0, &w0, b));
        // Only what is asked for is computed.
        assert!(be.linear_backward(&x, &w, &y, &weights, act, InputGrad::Skipped, None).is_none());
    }
}

#[test]
fn tanh_gaussian_backward_matches_finite_differences() {
    let be = Be::new();
    let (p, rows, a) = (2, 6, 3);
    let mut head = random([p, rows, 2 * a], 5, 0.8);
    // One log σ beyond each end of the clamp: its gradient must be zero.
    head.data[a] = 2.5;
    head.data[2 * a + a] = -21.0;
    let eps = random([p, rows, a], 6, 1.0);
    let wa = random([p, rows, a], 7, 1.0);
    let wl = random([p, rows, 1], 8, 1.0);
    let loss = |h: &T| {
        let (act, logp) = be.tanh_gaussian(h, &eps);
        let s1: f64 = act.data.iter().zip(&wa.data).map(|(x, y)| x * y).sum();
        let s2: f64 = logp.data.iter().zip(&wl.data).map(|(x, y)| x * y).sum();
        s1 + s2
    };
    let analytic = be.tanh_gaussian_backward(&head, &eps, &wa, &wl);
    assert_eq!(analytic.data[a], 0.0);
    assert_eq!(analytic.data[2 * a + a], 0.0);
    check_grad("tanh_gaussian dhead", &mut head, &analytic, loss);

    // The log-probability is the density of the squashed Gaussian: for one dimension,
    // log N(u; μ, σ) − log(1 − tanh²u + 1e-6) at u = μ + σ·eps.
    let h1 = T { data: vec![0.3, -0.5], shape: [1, 1, 2] };
    let e1 = T { data: vec![0.7], shape: [1, 1, 1] };
    let (act, logp) = be.tanh_gaussian(&h1, &e1);
    let sigma = (-0.5f64).exp();
    let u = 0.3 + sigma * 0.7;
    let expected =
        -0.5 * 0.49 - (-0.5) - 0.5 * (2.0 * std::f64::consts::PI).ln() - (1.0 - u.tanh().powi(2) + 1e-6).ln();
    assert!((act.data[0] - u.tanh()).abs() < 1e-12);
    assert!((logp.data[0] - expected).abs() < 1e-12);
}

#[test]
fn losses_backward_match_finite_differences() {
    let be = Be::new();
    let (p, rows, k) = (2, 7, 5);
    // The twin critics' MSE.
    let mut q = random([2 * p, rows, 1], 9, 1.0);
    let y = random([p, rows, 1], 10, 1.0);
    let (_, dq) = be.mse(&q, &y);
    check_grad("mse dq of twin critics", &mut q, &dq, |q| total(&be.mse(q, &y).0));
    // One network's (V's) MSE.
    let mut v = random([p, rows, 1], 11, 1.0);
    let (_, dv) = be.mse(&v, &y);
    check_grad("mse dv of one network", &mut v, &dv, |v| total(&be.mse(v, &y).0));
    // Softmax cross-entropy over the first 3 of 5 outputs in run 0 and 4 in run 1, labels below 3.
    let mut logits = random([p, rows, k], 12, 1.5);
    let z = T { data: (0..p * rows).map(|i| (i % 3) as f64).collect(), shape: [p, rows, 1] };
    let widths = [3, 4];
    let skills = T { data: vec![3.0, 0.0, 4.0, 0.0], shape: [p, 1, 2] };
    let (_, dl) = be.softmax_cross_entropy(&logits, &z, &skills);
    for (i, row) in dl.data.chunks(k).enumerate() {
        assert!(row[widths[i / rows]..].iter().all(|&g| g == 0.0), "inactive outputs get no gradient");
        assert!(row[..widths[i / rows]].iter().all(|&g| g != 0.0), "active outputs get a gradient");
    }
    check_grad("softmax_cross_entropy dlogits", &mut logits, &dl, |l| {
        total(&be.softmax_cross_entropy(l, &z, &skills).0)
    });
    // The loss is the mean of −log q(z|s) from log_softmax_pick.
    let (logq, _) = be.log_softmax_pick(&logits, &z, &skills, Pick::LogQ);
    let ce = be.softmax_cross_entropy(&logits, &z, &skills).0;
    for r in 0..p {
        let mean = -logq.data[r * rows..(r + 1) * rows].iter().sum::<f64>() / rows as f64;
        assert!((ce.data[r] - mean).abs() < 1e-12);
    }
    // Actor objective, through the smaller of the twin critics.
    let mut logp = random([p, rows, 1], 13, 1.0);
    let mut q = random([2 * p, rows, 1], 14, 1.0);
    // α = exp(log α) of each run.
    let log_alpha = T { data: vec![0.1f64.ln(), 0.3f64.ln()], shape: [p, 1, 1] };
    let (_, dlogp, dq) = be.actor_loss(&logp, &q, &log_alpha);
    assert!((0..p * rows).all(|i| (dq.data[i] == 0.0) != (dq.data[p * rows + i] == 0.0)), "one critic per row");
    let q0 = q.clone();
    check_grad("actor_loss dlogp", &mut logp, &dlogp, |l| total(&be.actor_loss(l, &q0, &log_alpha).0));
    let l0 = logp.clone();
    check_grad("actor_loss dq", &mut q, &dq, |q| total(&be.actor_loss(&l0, q, &log_alpha).0));
    // The soft target takes the smaller target critic of each row.
    let (r, lp) = (random([p, rows, 1], 15, 1.0), random([p, rows, 1], 16, 1.0));
    let done = T { data: (0..p * rows).map(|i| (i % 3 == 0) as u8 as f64).collect(), shape: [p, rows, 1] };
    let gamma = 0.9f32;
    let y = be.soft_target(&r, &done, &q, &lp, &log_alpha, gamma);
    for i in 0..p * rows {
        let (run, q_min) = (i / rows, q.data[i].min(q.data[p * rows + i]));
        let alpha = [0.1, 0.3][run];
        let want = r.data[i] + gamma as f64 * (1.0 - done.data[i]) * (q_min - alpha * lp.data[i]);
        assert!((y.data[i] - want).abs() < 1e-12, "soft_target[{i}]");
    }
    // SAC v1: V's target min_i Q_i − α log π, and the critics' r + γ(1 − done) V'(s').
    let v_target = be.soft_value(&q, &lp, &log_alpha);
    let v_next = random([p, rows, 1], 17, 1.0);
    let y = be.value_target(&r, &done, &v_next, gamma);
    for i in 0..p * rows {
        let (run, q_min) = (i / rows, q.data[i].min(q.data[p * rows + i]));
        let alpha = [0.1, 0.3][run];
        assert!((v_target.data[i] - (q_min - alpha * lp.data[i])).abs() < 1e-12, "soft_value[{i}]");
        let want = r.data[i] + gamma as f64 * (1.0 - done.data[i]) * v_next.data[i];
        assert!((y.data[i] - want).abs() < 1e-12, "value_target[{i}]");
    }
    // Temperature loss −log α · mean(log π + target).
    let mut log_alpha = T { data: vec![0.2f64.ln(), 0.05f64.ln()], shape: [p, 1, 1] };
    let g = be.alpha_grad(&logp, -3.0);
    check_grad("alpha dlog_alpha", &mut log_alpha, &g, |la| {
        let m = be.mean(&logp);
        (0..p).map(|r| -la.data[r] * (m.data[r] - 3.0)).sum()
    });
}

fn small_agent(auto_alpha: bool) -> (Agent<Be>, Batch<T>) {
    small_agent_of(auto_alpha, Learner::SacV2)
}

/// A small agent of `learner` whose target networks differ from the networks they follow, and a
/// batch for it.
fn small_agent_of(auto_alpha: bool, learner: Learner) -> (Agent<Be>, Batch<T>) {
    let be = Be::new();
    let cfg = AgentConfig {
        obs_dim: 3,
        act_dim: 2,
        max_skills: 4,
        hidden: 6,
        lr: 3e-4,
        gamma: 0.9,
        tau: 0.05,
        alpha: 0.2,
        auto_alpha,
        runs: 2,
        seed: 17,
        run_seeds: None,
        init: Default::default(),
        disc_input: Default::default(),
        learner,
        task_reward: false,
        actor_delay: 0,
        disc_columns: Vec::new(),
    };
    let mut agent = Agent::new(&be, cfg);
    // Targets differ from the networks they follow, as they do after a few updates.
    let targets = agent.critic_target.iter_mut().chain(agent.value.iter_mut().map(|v| &mut v.target));
    for t in targets.flat_map(|t| &mut t.params) {
        for (i, v) in t.data.iter_mut().enumerate() {
            *v += 0.05 * ((i % 7) as f64 - 3.0);
        }
    }
    let (p, rows) = (2, 8);
    let action = random([p, rows, 2], 21, 0.5).data.iter().map(|x| x.tanh()).collect();
    let batch = Batch {
        obs: random([p, rows, 3], 20, 1.0),
        action: T { data: action, shape: [p, rows, 2] },
        next_obs: random([p, rows, 3], 22, 1.0),
        skill: T { data: (0..p * rows).map(|i| (i % 3) as f64).collect(), shape: [p, rows, 1] },
        done: T { data: (0..p * rows).map(|i| if i % 5 == 0 { 1.0 } else { 0.0 }).collect(), shape: [p, rows, 1] },
        reward: None,
    };
    (agent, batch)
}

/// Three skills in play, in each of the agent's runs.
fn skills(be: &Be) -> Skills<T> {
    SkillCount::new(3, 3).for_runs(be, 2)
}

#[test]
fn critic_loss_gradient_matches_finite_differences() {
    let be = Be::new();
    let (mut agent, batch) = small_agent(false);
    let noise = agent.update_noise(&be, &batch);
    let inputs = agent.inputs(&be, &batch);
    let reward = agent.pseudo_reward(&be, &batch, &skills(&be)).reward;
    // The actor's pass does not depend on the critics.
    let pass = agent.actor_pass(&be, &inputs, &noise);
    let (_, grads) = agent.critic_grads(&be, &batch, &inputs, &pass, &reward);
    for (i, g) in grads.iter().enumerate() {
        let mut param = agent.critic.params[i].clone();
        check_grad(&format!("critic loss param {i}"), &mut param, g, |v| {
            agent.critic.params[i] = v.clone();
            total(&agent.critic_grads(&be, &batch, &inputs, &pass, &reward).0)
        });
    }
}

#[test]
fn actor_loss_gradient_matches_finite_differences() {
    let be = Be::new();
    let (mut agent, batch) = small_agent(false);
    let noise = agent.update_noise(&be, &batch);
    let inputs = agent.inputs(&be, &batch);
    let grads = agent.actor_grads(&be, &inputs, &agent.actor_pass(&be, &inputs, &noise)).grads;
    for (i, g) in grads.iter().enumerate() {
        let mut param = agent.actor.params[i].clone();
        check_grad(&format!("actor loss param {i}"), &mut param, g, |v| {
            agent.actor.params[i] = v.clone();
            // The pass again, through the perturbed actor.
            total(&agent.actor_grads(&be, &inputs, &agent.actor_pass(&be, &inputs, &noise)).loss)
        });
    }
}

#[test]
fn the_updates_mean_reward_is_the_mean_of_the_batchs_pseudo_rewards_at_s_next() {
    // The reference rules' Diverse1 sums each update's batch of pseudo-rewards at s' (the
    // critics' target's), whichever state the discriminator learns from.
    let be = Be::new();
    for disc_input in [DiscInput::Next, DiscInput::Current] {
        let (mut agent, batch) = small_agent(false);
        agent.cfg.disc_input = disc_input;
        // Paper rules (softmax over the n active skills) and reference rules (over all outputs),
        // a different n in each run.
        let counts: Vec<SkillCount> = [(3, 4), (4, 4)].map(|(a, s)| SkillCount::new(a, s)).to_vec();
        let skills = Skills::new(&be, counts);
        let scored = agent.pseudo_reward(&be, &batch, &skills);
        let rows = be.shape(&scored.reward)[1];
        let expected: Vec<f64> = scored.reward.data.chunks(rows).map(|r| r.iter().sum::<f64>() / rows as f64).collect();
        let stats = agent.update(&be, &batch, &skills);
        let got = be.download(&stats.reward_mean);
        for (p, (&g, &e)) in got.iter().zip(&expected).enumerate() {
            assert!((g as f64 - e).abs() < 1e-6, "{disc_input:?} run {p}: {g} against {e}");
            assert!(e.abs() > 1e-3, "a reward that tells the cases apart");
        }
    }
}

#[test]
fn discriminator_loss_gradient_matches_finite_differences() {
    let be = Be::new();
    let (mut agent, batch) = small_agent(false);
    let skills = skills(&be);
    let scored = agent.pseudo_reward(&be, &batch, &skills);
    let (_, grads) = agent.disc_grads(&be, &batch, &scored.logits, &scored.cache, &skills);
    for (i, g) in grads.iter().enumerate() {
        let mut param = agent.disc.params[i].clone();
        check_grad(&format!("discriminator loss param {i}"), &mut param, g, |v| {
            agent.disc.params[i] = v.clone();
            let scored = agent.pseudo_reward(&be, &batch, &skills);
            total(&agent.disc_grads(&be, &batch, &scored.logits, &scored.cache, &skills).0)
        });
    }
}

#[test]
fn pseudo_reward_is_log_q_minus_log_p() {
    let be = Be::new();
    let (agent, batch) = small_agent(false);
    // Run 0 under reference rules (a softmax over all 4 outputs, 3 in play), run 1 with 4 in play.
    let counts = vec![SkillCount::new(3, 4), SkillCount::new(4, 4)];
    let scored = agent.pseudo_reward(&be, &batch, &Skills::new(&be, counts.clone()));
    let (k, rows) = (4, be.shape(&batch.skill)[1]);
    for (i, r) in scored.reward.data.iter().enumerate() {
        let row = &scored.logits.data[i * k..(i + 1) * k];
        let lse = row.iter().map(|x| x.exp()).sum::<f64>().ln();
        let z = batch.skill.data[i] as usize;
        // log p(z) reaches the backend as an f32 constant.
        let log_n = (counts[i / rows].active as f64).ln();
        assert!((r - (row[z] - lse + log_n)).abs() < 1e-6);
    }
}

#[test]
fn an_update_moves_every_network_and_auto_alpha() {
    let be = Be::new();
    let (mut agent, batch) = small_agent(true);
    let before = (agent.actor.params.clone(), agent.critic.params.clone(), agent.disc.params.clone());
    let target_before = agent.critic_target.as_ref().unwrap().params.clone();
    let la = agent.log_alpha.clone();
    agent.update(&be, &batch, &skills(&be));
    assert!(agent.actor.params.iter().zip(&before.0).all(|(a, b)| a != b));
    assert!(agent.critic.params.iter().zip(&before.1).all(|(a, b)| a != b));
    assert!(agent.disc.params.iter().zip(&before.2).all(|(a, b)| a != b));
    assert_ne!(agent.log_alpha, la);
    // Polyak: target ← (1 − τ)·target + τ·critic (critic after its step).
    for ((t, t0), c) in
        agent.critic_target.as_ref().unwrap().params.iter().zip(&target_before).zip(&agent.critic.params)
    {
        for i in 0..t.data.len() {
            let tau = 0.05f32 as f64;
            assert!((t.data[i] - ((1.0 - tau) * t0.data[i] + tau * c.data[i])).abs() < 1e-12);
        }
    }
}

/// The discriminator learns from the state its settings name: its update's loss is the
/// cross-entropy of q(·|s') (the paper's text) or of q(·|s) (the published code), before its step.
#[test]
fn the_discriminator_learns_from_the_state_its_settings_name() {
    use iterdiayn_gpu::algo::DiscInput;
    let be = Be::new();
    for (input, at_next) in [(DiscInput::Next, true), (DiscInput::Current, false)] {
        let (mut agent, batch) = small_agent(false);
        agent.cfg.disc_input = input;
        let x = if at_next { &batch.next_obs } else { &batch.obs };
        let (logits, cache) = agent.disc.forward_cached(&be, x);
        let (want, want_grads) = agent.disc_grads(&be, &batch, &logits, &cache, &skills(&be));
        let before = agent.disc.params.clone();
        let stats = agent.update(&be, &batch, &skills(&be));
        assert_eq!(stats.disc_loss.data, want.data, "{input:?}");
        // Adam's first step moves each weight against its gradient's sign, by the learning rate.
        for ((b, a), g) in before.iter().zip(&agent.disc.params).zip(&want_grads) {
            for ((b, a), g) in b.data.iter().zip(&a.data).zip(&g.data) {
                if g.abs() > 1e-4 {
                    assert!(((b - a) - 3e-4 * g.signum()).abs() < 1e-6, "{input:?}: {b} -> {a} with gradient {g}");
                }
            }
        }
    }
}

#[test]
fn state_value_loss_gradient_matches_finite_differences() {
    let be = Be::new();
    let (mut agent, batch) = small_agent_of(false, Learner::SacV1);
    let noise = agent.update_noise(&be, &batch);
    let inputs = agent.inputs(&be, &batch);
    let pass = agent.actor_pass(&be, &inputs, &noise);
    let q_pi = agent.actor_grads(&be, &inputs, &pass).q_pi;
    let grads = agent.value_grads(&be, &inputs, &pass, &q_pi).1;
    for (i, g) in grads.iter().enumerate() {
        let mut param = agent.value.as_ref().unwrap().net.params[i].clone();
        check_grad(&format!("value loss param {i}"), &mut param, g, |v| {
            agent.value.as_mut().unwrap().net.params[i] = v.clone();
            total(&agent.value_grads(&be, &inputs, &pass, &q_pi).0)
        });
    }
}

/// Under SAC v1 each network's gradient is taken before any network steps (as the published
/// code's losses are all built before its first optimiser step): Adam's first step moves each
/// weight by lr·g/(|g| + ε), so the weights after one update show which gradient moved them.
#[test]
fn the_value_learner_steps_every_network_from_gradients_taken_before_any_step() {
    let be = Be::new();
    let (mut agent, batch) = small_agent_of(false, Learner::SacV1);
    assert!(agent.critic_target.is_none(), "SAC v1 has no target critics");
    let skills = skills(&be);
    let noise = agent.update_noise(&be, &batch);
    let inputs = agent.inputs(&be, &batch);
    let reward = agent.pseudo_reward(&be, &batch, &skills).reward;
    let pass = agent.actor_pass(&be, &inputs, &noise);
    let actor = agent.actor_grads(&be, &inputs, &pass);
    let value_grads = agent.value_grads(&be, &inputs, &pass, &actor.q_pi).1;
    let value = agent.value.as_ref().unwrap();
    let v_next = value.target.forward(&be, &inputs.s_next);
    let target = be.value_target(&reward, &batch.done, &v_next, agent.cfg.gamma);
    let critic_grads = agent.critic_grads_towards(&be, &batch, &inputs, &target).1;
    let before = (agent.actor.params.clone(), value.net.params.clone(), agent.critic.params.clone());
    let target_before = value.target.params.clone();

    agent.update(&be, &batch, &skills);
    let lr = agent.cfg.lr as f64;
    let value = agent.value.as_ref().unwrap();
    for (name, after, before, grads) in [
        ("actor", &agent.actor.params, &before.0, &actor.grads),
        ("value", &value.net.params, &before.1, &value_grads),
        ("critic", &agent.critic.params, &before.2, &critic_grads),
    ] {
        for (i, ((a, b), g)) in after.iter().zip(before).zip(grads).enumerate() {
            for j in 0..a.data.len() {
                let g = g.data[j];
                let want = b.data[j] - lr * g / (g.abs() + 1e-8f32 as f64);
                assert!((a.data[j] - want).abs() < 1e-12, "{name} param {i}[{j}]: {} against {want}", a.data[j]);
            }
        }
    }
    // V' ← (1 − τ)·V' + τ·V, with V after its step.
    let tau = agent.cfg.tau as f64;
    for ((t, t0), v) in value.target.params.iter().zip(&target_before).zip(&value.net.params) {
        for i in 0..t.data.len() {
            assert!((t.data[i] - ((1.0 - tau) * t0.data[i] + tau * v.data[i])).abs() < 1e-12);
        }
    }
}
