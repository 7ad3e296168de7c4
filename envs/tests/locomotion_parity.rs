//! The MuJoCo suite against Gymnasium 1.4.0's `-v5` environments on MuJoCo 3.17.0: the same
//! (float32) actions from the zero-noise start give the same observations, rewards and ground
//! positions, and terminate on the same step. The data is made by
//! `scripts/locomotion_parity.py`; values are compared within 1e-5, relative past magnitude 1
//! (Humanoid's contact forces reach the hundreds, where an f32 observation holds 1e-5 only
//! relatively).
#![cfg(feature = "mujoco")]

use iterdiayn_envs::locomotion::{Body, Contact, Locomotion, Options, BODIES};
use iterdiayn_envs::Env;

const TOL: f64 = 1e-5;

fn close(got: f64, want: f64) -> bool {
    (got - want).abs() <= TOL * want.abs().max(1.0)
}

fn floats(v: &serde_json::Value) -> Vec<f64> {
    v.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect()
}

fn data(body: Body) -> serde_json::Value {
    let name = body.definition().env.name();
    let path = format!("{}/tests/data/{name}_parity.json", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    let v: serde_json::Value = serde_json::from_str(&text).expect("parity data parses");
    assert_eq!(v["meta"]["mujoco"], "3.17.0");
    assert_eq!(v["meta"]["env"], body.definition().env.published_id());
    v
}

fn options(case: &serde_json::Value) -> Options {
    let o = &case["options"];
    Options {
        reset_noise: Some(0.0),
        exclude_current_positions: o["exclude_current_positions_from_observation"].as_bool().unwrap_or(true),
        contact_forces: o["include_cfrc_ext_in_observation"].as_bool().unwrap_or(true),
        terminate_when_unhealthy: o["terminate_when_unhealthy"].as_bool().unwrap_or(true),
    }
}

fn replay(body: Body) {
    let v = data(body);
    let cases = v["cases"].as_array().unwrap();
    assert!(cases.len() >= 9, "{body:?}: {} cases", cases.len());
    let mut terminated_cases = 0;
    for case in cases {
        let name = case["name"].as_str().unwrap();
        let mut env = Locomotion::new(body, options(case));
        let start = floats(&case["start"]);
        assert_eq!(env.spec().obs_dim(), start.len(), "{body:?} {name}: observation width");
        let mut obs = vec![0.0f32; start.len()];
        env.reset(0, &mut obs);
        for (i, (o, e)) in obs.iter().zip(&start).enumerate() {
            assert!(close(*o as f64, *e), "{body:?} {name}: start obs {i}: {o} vs {e}");
        }
        let steps = case["actions"].as_array().unwrap();
        for (t, a) in steps.iter().enumerate() {
            let a: Vec<f32> = floats(a).iter().map(|&x| x as f32).collect();
            let s = env.step(&a, &mut obs);
            for (i, (o, e)) in obs.iter().zip(floats(&case["obs"][t])).enumerate() {
                assert!(close(*o as f64, e), "{body:?} {name} step {t} obs {i}: {o} vs {e}");
            }
            let r = case["reward"][t].as_f64().unwrap();
            assert!(close(s.reward, r), "{body:?} {name} step {t}: reward {} vs {r}", s.reward);
            assert_eq!(s.terminated, case["terminated"][t].as_bool().unwrap(), "{body:?} {name} step {t}");
            assert_eq!(env.is_healthy(), case["healthy"][t].as_bool().unwrap(), "{body:?} {name} step {t}: health");
            let [x, y] = env.ground_position();
            let (wx, wy) = (case["x"][t].as_f64().unwrap(), case["y"][t].as_f64().unwrap());
            assert!(close(x, wx) && close(y, wy), "{body:?} {name} step {t}: at ({x}, {y}) vs ({wx}, {wy})");
            assert!(!env.unstable(), "{body:?} {name} step {t}: a recorded episode is not one MuJoCo reset");
        }
        terminated_cases += case["terminated"].as_array().unwrap().last().unwrap().as_bool().unwrap() as usize;
    }
    // The health rule is exercised where there is one: some sequences end in a fall, and where
    // the rule can be turned off, one sequence runs on through unhealthy states.
    let never = body.definition().health == iterdiayn_envs::locomotion::Health::Always;
    assert_eq!(terminated_cases == 0, never, "{body:?}: {terminated_cases} sequences terminated");
    let on_through = cases.iter().find(|c| c["options"]["terminate_when_unhealthy"] == false);
    assert_eq!(on_through.is_some(), body.definition().env.ends_when_unhealthy(), "{body:?}");
    if let Some(case) = on_through {
        let health = case["healthy"].as_array().unwrap();
        assert!(health.len() == 200 && health.iter().any(|h| h == false), "{body:?}: never unhealthy");
    }
}

#[test]
fn the_registry_names_the_suite_as_its_definitions_do() {
    let envs: Vec<_> = BODIES.iter().map(|b| b.definition().env).collect();
    assert_eq!(envs, iterdiayn_envs::EnvId::MUJOCO_SUITE);
    for body in BODIES {
        let d = body.definition();
        assert_eq!(d.env.body(), Some(body), "{body:?}");
        assert_eq!(d.env.has_contact_forces(), d.contact != Contact::Ignored, "{body:?}");
    }
}

/// A start state far past what the integrator holds: MuJoCo resets the data in the first step
/// and the environment says so, every body of the suite and Hopper, until its next reset.
#[test]
fn a_simulation_mujoco_reset_is_reported_until_the_next_reset() {
    for body in BODIES.into_iter().chain([Body::Hopper]) {
        let mut env = Locomotion::new(body, Options { reset_noise: Some(1e6), ..Options::default() });
        let mut obs = vec![0.0f32; env.spec().obs_dim()];
        let action = vec![0.0f32; env.spec().act_dim()];
        for seed in 0..2 {
            env.reset(seed, &mut obs);
            assert!(!env.unstable(), "{body:?}: a reset starts a simulation MuJoCo has not reset");
            env.step(&action, &mut obs);
            assert!(env.unstable(), "{body:?}: a start state of noise 1e6 is past what MuJoCo holds");
        }
        // The same body at its own noise, stepped with the bounds' actions, never is.
        let mut env = Locomotion::new(body, Options::default());
        let high = env.spec().act_high.clone();
        env.reset(0, &mut obs);
        for t in 0..200 {
            let a: Vec<f32> = high.iter().map(|&h| if t % 20 < 10 { h } else { -h }).collect();
            env.step(&a, &mut obs);
            assert!(!env.unstable(), "{body:?} step {t}: the bounds' actions are within what MuJoCo holds");
        }
    }
}

#[test]
fn half_cheetah_matches_gymnasium() {
    replay(Body::HalfCheetah);
}

#[test]
fn ant_matches_gymnasium() {
    replay(Body::Ant);
}

#[test]
fn walker2d_matches_gymnasium() {
    replay(Body::Walker2d);
}

#[test]
fn swimmer_matches_gymnasium() {
    replay(Body::Swimmer);
}

#[test]
fn humanoid_matches_gymnasium() {
    replay(Body::Humanoid);
}
