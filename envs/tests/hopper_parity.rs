//! Hopper against Gymnasium's Hopper-v4 on MuJoCo 3.17.0: the same actions from the zero-noise
//! start give the same observations and rewards (within 1e-5) and terminate on the same step.
//! The data is made by `scripts/hopper_parity.py` (Gymnasium, PyPI's mujoco==3.17.0).
#![cfg(feature = "mujoco")]

use iterdiayn_envs::locomotion::{Body, Locomotion, Options};
use iterdiayn_envs::{Env, TimeLimit};

/// Hopper-v3 with reset noise `scale`.
fn hopper(scale: f64) -> Locomotion {
    Locomotion::new(Body::Hopper, Options { reset_noise: Some(scale), ..Options::default() })
}

const TOL: f64 = 1e-5;

fn cases() -> Vec<serde_json::Value> {
    let text = include_str!("data/hopper_parity.json");
    let v: serde_json::Value = serde_json::from_str(text).expect("parity data parses");
    assert_eq!(v["meta"]["mujoco"], "3.17.0");
    v["cases"].as_array().unwrap().clone()
}

fn floats(v: &serde_json::Value) -> Vec<f64> {
    v.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect()
}

#[test]
fn matches_gymnasium_step_for_step() {
    let cases = cases();
    assert!(cases.len() >= 5);
    for case in &cases {
        let name = case["name"].as_str().unwrap();
        let mut env = hopper(0.0);
        let mut obs = [0.0f32; 11];
        env.reset(0, &mut obs);
        for (o, e) in obs.iter().zip(floats(&case["start"])) {
            assert!((*o as f64 - e).abs() < TOL, "{name}: start {obs:?}");
        }
        let steps = case["actions"].as_array().unwrap();
        for (t, a) in steps.iter().enumerate() {
            let a: Vec<f32> = floats(a).iter().map(|&x| x as f32).collect();
            let s = env.step(&a, &mut obs);
            let want = floats(&case["obs"][t]);
            for (i, (o, e)) in obs.iter().zip(&want).enumerate() {
                assert!((*o as f64 - e).abs() < TOL, "{name} step {t} obs {i}: {o} vs {e}");
            }
            let r = case["reward"][t].as_f64().unwrap();
            assert!((s.reward - r).abs() < TOL, "{name} step {t}: reward {} vs {r}", s.reward);
            assert_eq!(s.terminated, case["terminated"][t].as_bool().unwrap(), "{name} step {t}");
        }
        assert!(case["terminated"].as_array().unwrap().last().unwrap().as_bool().unwrap(), "{name} ends terminated");
    }
}

fn standing() -> ([f64; 6], [f64; 6]) {
    ([0.0, 1.25, 0.0, 0.0, 0.0, 0.0], [0.0; 6])
}

#[test]
fn each_unhealthy_condition_terminates() {
    let mut env = hopper(0.0);
    let mut obs = [0.0f32; 11];
    let (q, v) = standing();
    env.set_state(&q, &v, &mut obs);
    assert!(env.is_healthy());
    let mut check = |q: [f64; 6], v: [f64; 6], healthy: bool, what: &str| {
        env.set_state(&q, &v, &mut obs);
        assert_eq!(env.is_healthy(), healthy, "{what}");
    };
    check([0.0, 0.69, 0.0, 0.0, 0.0, 0.0], [0.0; 6], false, "z below 0.7");
    check([0.0, 0.71, 0.0, 0.0, 0.0, 0.0], [0.0; 6], true, "z just above 0.7");
    check([0.0, 1.25, 0.21, 0.0, 0.0, 0.0], [0.0; 6], false, "torso angle above 0.2");
    check([0.0, 1.25, -0.21, 0.0, 0.0, 0.0], [0.0; 6], false, "torso angle below -0.2");
    check([0.0, 1.25, 0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 101.0, 0.0, 0.0], false, "a velocity beyond 100");
    check([0.0, 1.25, 0.0, 0.0, 0.0, 0.0], [150.0, 0.0, 0.0, 0.0, 0.0, 0.0], false, "x velocity counts too");
    check([500.0, 1.25, 0.0, 0.0, 0.0, 0.0], [0.0; 6], true, "rootx is not part of the health state");
    // A step into an unhealthy state is terminated.
    env.set_state(&[0.0, 1.25, 0.19, 0.0, 0.0, 0.0], &[0.0, 0.0, 5.0, 0.0, 0.0, 0.0], &mut obs);
    let s = env.step(&[0.0; 3], &mut obs);
    assert!(s.terminated && obs[1] > 0.2, "{obs:?}");
}

#[test]
fn observations_clip_velocities_at_ten() {
    let mut env = hopper(0.0);
    let mut obs = [0.0f32; 11];
    let (q, _) = standing();
    env.set_state(&q, &[25.0, -12.0, 3.0, 0.5, -10.5, 9.0], &mut obs);
    assert_eq!(&obs[..5], &[1.25, 0.0, 0.0, 0.0, 0.0]);
    assert_eq!(&obs[5..], &[10.0, -10.0, 3.0, 0.5, -10.0, 9.0]);
}

#[test]
fn reset_noise_stays_within_its_scale_and_truncation_is_not_termination() {
    let mut env = hopper(5e-3);
    let mut obs = [0.0f32; 11];
    let mut seen = Vec::new();
    for seed in 0..20 {
        env.reset(seed, &mut obs);
        let (q, v) = (env.qpos().to_vec(), env.qvel().to_vec());
        assert!(
            (q[1] - 1.25).abs() <= 5e-3
                && q.iter().enumerate().all(|(i, x)| (x - [0.0, 1.25, 0.0, 0.0, 0.0, 0.0][i]).abs() <= 5e-3)
        );
        assert!(v.iter().all(|x| x.abs() <= 5e-3));
        seen.push(q[0]);
    }
    assert!(seen.iter().any(|&x| x != seen[0]), "noise differs between seeds");
    // The time limit truncates a healthy episode without terminating it.
    let mut env = TimeLimit::new(Box::new(hopper(0.0)), Some(20));
    env.reset(0, &mut obs);
    for t in 1..=20 {
        let s = env.step(&[0.0; 3], &mut obs);
        assert!(!s.terminated);
        assert_eq!(s.truncated, t == 20);
    }
    assert_eq!(iterdiayn_envs::spec("hopper").unwrap().max_episode_steps, 1000);
}

/// With `exclude_current_positions` false, as Gymnasium's keyword of that name, rootx leads the
/// observation (12 values) and is the spec's position column; the rest is the usual 11.
#[test]
fn the_position_option_puts_rootx_first() {
    let options = Options { reset_noise: Some(0.0), exclude_current_positions: false, ..Options::default() };
    let mut with = Locomotion::new(Body::Hopper, options);
    let mut without = hopper(0.0);
    assert_eq!((with.spec().obs_dim(), with.spec().position_columns.clone()), (12, vec![0]));
    assert!(without.spec().position_columns.is_empty());
    let (mut a, mut b) = ([0.0f32; 12], [0.0f32; 11]);
    with.reset(0, &mut a);
    without.reset(0, &mut b);
    for _ in 0..30 {
        with.step(&[0.5, -0.3, 0.8], &mut a);
        without.step(&[0.5, -0.3, 0.8], &mut b);
    }
    assert_eq!(a[0] as f64, with.qpos()[0] as f32 as f64);
    assert!(a[0].abs() > 1e-3, "the hopper moved: {a:?}");
    assert_eq!(&a[1..], &b[..]);
}
