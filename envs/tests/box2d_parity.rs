//! The Box2D walker against Gymnasium's BipedalWalker-v3 and BipedalWalkerHardcore-v3 on PyPI's
//! Box2D 2.3.10: from `reset(seed=S)` on a new environment, the same float32 actions give the
//! same observations, rewards, terminations and hull positions. The data is made by
//! `scripts/bipedal_parity.py`.
//!
//! Built from the same C++ source as PyPI's `box2d` 2.3.10 (pybox2d's copy of Box2D 2.3, see
//! `scripts/setup-box2d.sh`), the episodes are the same bit for bit: every observation is the
//! float32 Gymnasium returned. A build of other Box2D source drifts apart instead: Box2D 2.3.1 as
//! the `wrapped2d` crate bundles it (a newer polygon collider and sweep interpolation) was off
//! by 1e-6 after the first step and by more than 1e-4 after 56.
#![cfg(feature = "box2d")]

use iterdiayn_envs::make;

/// The largest difference allowed in a reward or the hull's x (float32 values written as
/// decimals: the data's rounding).
const TOL: f64 = 1e-6;

pub fn data() -> serde_json::Value {
    serde_json::from_str(include_str!("data/bipedal_parity.json")).expect("parity data parses")
}

fn floats(v: &serde_json::Value) -> Vec<f64> {
    v.as_array().expect("an array").iter().map(|x| x.as_f64().expect("a number")).collect()
}

#[test]
fn a_seed_and_its_actions_give_gymnasiums_episode() {
    let data = data();
    assert_eq!(data["box2d"], "2.3.10");
    let sequences = data["sequences"].as_array().expect("sequences");
    let mut worst = (0.0f64, String::new());
    let (mut full, mut falls, mut hits) = (0, 0, 0);
    for seq in sequences {
        let (name, seed) = (seq["env"].as_str().unwrap(), seq["seed"].as_u64().unwrap());
        let label = format!("{name} seed {seed} ({})", seq["policy"].as_str().unwrap());
        let mut env = make(name).unwrap();
        let mut obs = vec![0.0f32; 24];
        env.reset(seed, &mut obs);
        let mut compare = |what: String, ours: f64, theirs: f64| {
            let d = (ours - theirs).abs();
            if what.contains("observation") {
                assert_eq!(ours as f32, theirs as f32, "{label}: {what}: not Gymnasium's float32");
            }
            assert!(d <= TOL, "{label}: {what}: ours {ours}, Gymnasium's {theirs}");
            if d > worst.0 {
                worst = (d, format!("{label}: {what}"));
            }
        };
        for (i, (o, e)) in obs.iter().zip(floats(&seq["first_obs"])).enumerate() {
            compare(format!("first observation {i}"), *o as f64, e);
        }
        let actions = seq["actions"].as_array().unwrap();
        for (t, a) in actions.iter().enumerate() {
            let a: Vec<f32> = floats(a).iter().map(|&x| x as f32).collect();
            let s = env.step(&a, &mut obs);
            let want = floats(&seq["obs"][t]);
            for (i, (o, e)) in obs.iter().zip(&want).enumerate() {
                compare(format!("step {t} observation {i}"), *o as f64, *e);
            }
            hits += want[14..].iter().filter(|&&f| f < 1.0).count();
            compare(format!("step {t} reward"), s.reward, seq["reward"][t].as_f64().unwrap());
            compare(format!("step {t} hull x"), env.forward_position(), seq["x"][t].as_f64().unwrap());
            assert_eq!(s.terminated, seq["terminated"][t].as_bool().unwrap(), "{label}: step {t} termination");
            if s.terminated && s.reward == -100.0 {
                falls += 1;
            }
        }
        full += usize::from(actions.len() == 300);
    }
    assert!(
        full >= 3 && falls >= 3 && hits > 0,
        "the data covers whole sequences ({full}), falls ({falls}) and lidar hits ({hits})"
    );
    eprintln!("worst difference {:.3e} at {}", worst.0, worst.1);
}
