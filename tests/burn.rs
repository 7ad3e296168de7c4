//! The burn version of the update against ours: same weights, same batch, same noise.
#![cfg(feature = "burn")]

#[path = "suite/common/mod.rs"]
mod common;

use burn::tensor::Device;
use common::fixture::update_fixture;
use iterdiayn_gpu::algo::SkillCount;
use iterdiayn_gpu::backend::prelude::*;
use iterdiayn_gpu::backend::CpuBackend;
use iterdiayn_gpu::burn_sac::{run_of, weights_of, BurnAgent, BurnBatch};

/// Small sizes: 5 observations, 2 actions, 4 skills, hidden 32, batch 16.
const SIZES: (usize, usize, usize, usize, usize) = (5, 2, 4, 32, 16);

/// `|a − b| ≤ 1e-4 + 1e-3·max|b|` element by element (both in f32, different summation orders).
fn assert_close(what: &str, ours: &[f32], theirs: &[f32]) {
    assert_eq!(ours.len(), theirs.len(), "{what}: lengths");
    let scale = ours.iter().fold(0f32, |m, x| m.max(x.abs()));
    let tol = 1e-4 + 1e-3 * scale;
    for (i, (a, b)) in ours.iter().zip(theirs).enumerate() {
        assert!((a - b).abs() <= tol, "{what}[{i}]: ours {a}, burn {b} (tolerance {tol})");
    }
    assert!(scale > 0.0, "{what}: an all-zero gradient proves nothing");
}

#[test]
fn gradients_match_ours_on_the_same_weights_and_batch() {
    let be = CpuBackend::<f32>::new();
    let (obs, act, k, hidden, rows) = SIZES;
    let (agent, mut replay) = update_fixture(&be, obs, act, k, hidden, rows, 1);
    let skills = SkillCount::new(3, k);
    let table = skills.for_runs(&be, 1);
    let batch = replay.sample(&be, rows);

    // Ours, through the pieces `Agent::update` is made of, before any step.
    let noise = agent.update_noise(&be, &batch);
    let inputs = agent.inputs(&be, &batch);
    let scored = agent.pseudo_reward(&be, &batch, &table);
    let pass = agent.actor_pass(&be, &inputs, &noise);
    let (critic_loss, critic_grads) = agent.critic_grads(&be, &batch, &inputs, &pass, &scored.reward);
    let actor = agent.actor_grads(&be, &inputs, &pass);
    let (actor_loss, actor_grads) = (actor.loss, actor.grads);
    let (disc_loss, disc_grads) = agent.disc_grads(&be, &batch, &scored.logits, &scored.cache, &table);

    #[allow(deprecated)] // burn 0.22 marks ndarray deprecated; it is the backend the issue names
    let burn_agent = BurnAgent::from_agent(&be, &agent, &Device::ndarray());
    let b = BurnBatch::from_batch(&be, &batch, &noise, &burn_agent.device);
    let reward = burn_agent.pseudo_reward(&b, skills);
    assert_close(
        "pseudo-reward",
        &be.download(&scored.reward),
        &reward.clone().into_data().try_to_vec::<f32>().unwrap(),
    );

    let read = |t: burn::tensor::Tensor<1>| t.into_data().try_to_vec::<f32>().unwrap();
    let loss = burn_agent.critic_loss(&b, reward);
    let grads = loss.backward();
    assert_close("critic loss", &be.download(&critic_loss), &read(loss));
    for (copy, q) in [&burn_agent.critic.q1, &burn_agent.critic.q2].into_iter().enumerate() {
        for (i, theirs) in q.gradients(&grads).iter().enumerate() {
            assert_close(&format!("critic {copy} param {i}"), &run_of(&be, &critic_grads[i], copy, 2).0, theirs);
        }
    }

    let loss = burn_agent.actor_loss(&b);
    let grads = loss.backward();
    assert_close("actor loss", &be.download(&actor_loss), &read(loss));
    for (i, theirs) in burn_agent.actor.gradients(&grads).iter().enumerate() {
        assert_close(&format!("actor param {i}"), &run_of(&be, &actor_grads[i], 0, 1).0, theirs);
    }

    let loss = burn_agent.disc_loss(&b, skills);
    let grads = loss.backward();
    assert_close("discriminator loss", &be.download(&disc_loss), &read(loss));
    for (i, theirs) in burn_agent.disc.gradients(&grads).iter().enumerate() {
        assert_close(&format!("discriminator param {i}"), &run_of(&be, &disc_grads[i], 0, 1).0, theirs);
    }
}

/// Whole updates, Adam and Polyak included: the weights after three match ours.
#[test]
fn three_updates_match_ours() {
    let be = CpuBackend::<f32>::new();
    let (obs, act, k, hidden, rows) = SIZES;
    let (mut agent, mut replay) = update_fixture(&be, obs, act, k, hidden, rows, 1);
    let skills = SkillCount::new(k, k);
    let table = skills.for_runs(&be, 1);
    #[allow(deprecated)]
    let mut burn_agent = BurnAgent::from_agent(&be, &agent, &Device::ndarray());
    for _ in 0..3 {
        let batch = replay.sample(&be, rows);
        let noise = agent.update_noise(&be, &batch);
        let b = BurnBatch::from_batch(&be, &batch, &noise, &burn_agent.device);
        agent.update(&be, &batch, &table);
        burn_agent.update(&b, skills).read();
    }
    let nets = [
        ("actor", weights_of(&be, &agent.actor, 0, 1), &burn_agent.actor),
        ("critic 1", weights_of(&be, &agent.critic, 0, 2), &burn_agent.critic.q1),
        ("critic 2", weights_of(&be, &agent.critic, 1, 2), &burn_agent.critic.q2),
        ("target 1", weights_of(&be, agent.critic_target.as_ref().unwrap(), 0, 2), &burn_agent.critic_target.q1),
        ("discriminator", weights_of(&be, &agent.disc, 0, 1), &burn_agent.disc),
    ];
    for (name, ours, theirs) in nets {
        for (i, ((w, _), t)) in ours.iter().zip(theirs.weights()).enumerate() {
            assert_close(&format!("{name} param {i}"), w, &t);
        }
    }
}
