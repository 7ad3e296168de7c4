//! The rapier walker against Gymnasium's definition.

use super::*;
use crate::bipedal_walker::{Heuristic, FINISH_X, OBS_DIM};
use crate::TimeLimit;

/// The heuristic for `steps` steps from `seed`: (return, steps taken, distance, fell).
fn heuristic_run(seed: u64, steps: usize) -> (f64, usize, f32, bool) {
    let mut env = BipedalWalker::new(false);
    let mut obs = [0.0f32; OBS_DIM];
    env.reset(seed, &mut obs);
    let x0 = env.hull_position().x;
    let mut h = Heuristic::default();
    let mut total = 0.0;
    for t in 0..steps {
        let s = env.step(&h.act(&obs), &mut obs);
        total += s.reward;
        if s.terminated {
            return (total, t + 1, env.hull_position().x - x0, true);
        }
    }
    (total, steps, env.hull_position().x - x0, false)
}

fn stepped(
    env: &mut BipedalWalker,
    obs: &mut [f32; OBS_DIM],
    mut actions: impl FnMut(usize, &[f32]) -> [f32; 4],
    steps: usize,
) -> Vec<([f32; OBS_DIM], [f32; 4], Step, Vector)> {
    (0..steps)
        .map(|t| {
            let a = actions(t, obs);
            let s = env.step(&a, obs);
            (*obs, a, s, env.hull_position())
        })
        .collect()
}

#[test]
fn observation_layout_and_bounds() {
    let mut env = BipedalWalker::new(false);
    assert_eq!((env.spec().obs_dim(), env.spec().act_dim()), (24, 4));
    assert_eq!(env.spec().max_episode_steps, 1600);
    let mut obs = [0.0f32; OBS_DIM];
    env.reset(3, &mut obs);
    // The walker starts standing: both lower legs on the ground, hull level, at rest.
    assert_eq!((obs[8], obs[13]), (1.0, 1.0), "{obs:?}");
    assert!(obs[0].abs() < 0.05 && obs[2].abs() < 0.05, "{obs:?}");
    let mut h = Heuristic::default();
    for (o, _, _, _) in stepped(&mut env, &mut obs, |_, s| h.act(s), 150) {
        assert!(o.iter().all(|v| v.is_finite()));
        // Joint angles stay within their limits (a little slack for the soft solver).
        for (hip, knee) in [(o[4], o[6]), (o[9], o[11])] {
            assert!((-0.85..=1.15).contains(&hip), "hip {hip}");
            assert!((-0.65..=0.95).contains(&knee), "knee + 1 = {knee}");
        }
        assert!(o[8] == 0.0 || o[8] == 1.0);
        assert!(o[13] == 0.0 || o[13] == 1.0);
        assert!(o[14..].iter().all(|&f| f > 0.0 && f <= 1.0));
        for (i, v) in o.iter().enumerate() {
            assert!(*v >= env.spec().obs_low[i] - 1e-3 && *v <= env.spec().obs_high[i] + 1e-3, "obs {i} = {v}");
        }
    }
}

#[test]
fn lidar_reads_one_with_nothing_in_range_and_the_fraction_to_flat_ground() {
    let x: Vec<f32> = (0..50).map(|i| i as f32 * TERRAIN_STEP).collect();
    let flat = Terrain { y: vec![2.0; 50], x, obstacles: Vec::new() };
    let p1 = Vector::new(5.0, 4.5);
    for i in 0..10 {
        let a = 1.5 * i as f32 / 10.0;
        let p2 = Vector::new(p1.x + a.sin() * LIDAR_RANGE, p1.y - a.cos() * LIDAR_RANGE);
        // The ray reaches 2.5 below its start after 2.5 / cos(a) of its length.
        let expected = (2.5 / (a.cos() * LIDAR_RANGE)).min(1.0);
        assert!((flat.ray_fraction(p1, p2) - expected).abs() < 1e-5, "ray {i}");
    }
    assert_eq!(flat.ray_fraction(Vector::new(5.0, 20.0), Vector::new(5.0, 20.0 - LIDAR_RANGE)), 1.0);
    // The same through the environment on flat ground at a chosen height.
    let mut env = BipedalWalker::new(false);
    let mut obs = [0.0f32; OBS_DIM];
    env.reset_on_flat_ground(1.25, 0, &mut obs);
    let p = env.hull_position();
    let mut hits = 0;
    for i in 0..10 {
        let a = 1.5 * i as f32 / 10.0;
        let expected = ((p.y - 1.25) / (a.cos() * LIDAR_RANGE)).min(1.0);
        assert!((obs[14 + i] - expected).abs() < 1e-4, "lidar {i}: {} vs {expected}", obs[14 + i]);
        hits += usize::from(expected < 1.0);
    }
    assert!((3..10).contains(&hits), "both cases covered: {hits} rays hit");
}

#[test]
fn reward_is_progress_and_straightness_less_torque() {
    // Every step: r = 130·Δx/SCALE − 5·Δ|θ| − 0.00035·80·Σ|a|, so a walker that stands
    // still pays the torque cost alone.
    let mut env = BipedalWalker::new(false);
    let mut obs = [0.0f32; OBS_DIM];
    env.reset(1, &mut obs);
    let (mut x, mut ang) = (env.hull_position().x as f64, obs[0] as f64);
    let mut h = Heuristic::default();
    let run = stepped(&mut env, &mut obs, |t, s| if t % 7 == 0 { [0.3, -0.2, 0.0, 0.9] } else { h.act(s) }, 150);
    let alive: Vec<_> = run.into_iter().take_while(|r| !r.2.terminated).collect();
    assert!(alive.len() >= 60, "the walker fell at step {}", alive.len());
    for (o, a, s, p) in alive {
        let shaping = 130.0 * (p.x as f64 - x) / 30.0 - 5.0 * ((o[0] as f64).abs() - ang.abs());
        let torque: f64 = a.iter().map(|v| 0.00035 * 80.0 * (v.abs() as f64).min(1.0)).sum();
        assert!((s.reward - (shaping - torque)).abs() < 1e-4, "{} vs {}", s.reward, shaping - torque);
        (x, ang) = (p.x as f64, o[0] as f64);
    }
}

#[test]
fn hull_contact_ends_the_episode_with_minus_100() {
    // Hips forward and knees folded: the walker sits back onto its hull.
    let mut env = BipedalWalker::new(false);
    let mut obs = [0.0f32; OBS_DIM];
    env.reset(0, &mut obs);
    let run = stepped(&mut env, &mut obs, |_, _| [1.0, -1.0, 1.0, -1.0], 300);
    let end = run.iter().position(|r| r.2.terminated).expect("the walker falls");
    let (_, _, s, p) = run[end];
    assert_eq!(s.reward, -100.0);
    assert!(!s.truncated);
    assert!(p.x > 0.0 && p.x < FINISH_X, "ended by the hull touching ground, not by leaving the course");
    assert!(run[..end].iter().all(|r| r.2.reward > -100.0));
}

#[test]
fn truncation_at_the_step_limit_is_not_termination() {
    let mut env = TimeLimit::new(Box::new(BipedalWalker::new(false)), Some(60));
    let mut obs = [0.0f32; OBS_DIM];
    env.reset(2, &mut obs);
    let mut h = Heuristic::default();
    for t in 1..=60 {
        let a = h.act(&obs);
        let s = env.step(&a, &mut obs);
        assert!(!s.terminated, "step {t}");
        assert_eq!(s.truncated, t == 60);
    }
}

/// Seeds and thresholds of the walking test.
const WALK_SEEDS: [u64; 5] = [0, 1, 2, 3, 4];
const WALK_STEPS: usize = 200;
const WALK_DISTANCE: f32 = 3.5;

#[test]
fn the_heuristic_walks() {
    // From the flat start pad on normal terrain, 200 steps must carry the hull at least
    // 3.5 m forward without a fall and with a positive return, in at least 4 of 5 seeds.
    let results: Vec<_> = WALK_SEEDS.iter().map(|&s| heuristic_run(s, WALK_STEPS)).collect();
    let walked = results.iter().filter(|r| !r.3 && r.2 >= WALK_DISTANCE && r.0 > 0.0).count();
    assert!(walked >= 4, "{results:?}");
}

#[test]
fn a_seed_gives_one_trajectory() {
    let trajectory = |seed| {
        let mut env = BipedalWalker::new(false);
        let mut obs = [0.0f32; OBS_DIM];
        env.reset(seed, &mut obs);
        let mut h = Heuristic::default();
        stepped(&mut env, &mut obs, |_, s| h.act(s), 80).into_iter().map(|r| (r.0, r.2.reward)).collect::<Vec<_>>()
    };
    assert_eq!(trajectory(5), trajectory(5));
    assert_ne!(trajectory(5), trajectory(6), "the start push depends on the seed");
}

#[test]
fn terrain_follows_the_generator() {
    let t = Terrain::generate(&mut SplitMix64::new(4), false);
    assert_eq!(t.x.len(), TERRAIN_LENGTH);
    assert!(t.obstacles.is_empty());
    // The start pad is flat at TERRAIN_HEIGHT; grass beyond it wanders but stays near it.
    assert!(t.y[..=TERRAIN_STARTPAD].iter().all(|&y| y == gym::TERRAIN_HEIGHT as f32));
    assert!(t.y.iter().any(|&y| y != gym::TERRAIN_HEIGHT as f32));
    assert!(t.y.iter().all(|&y| (y - gym::TERRAIN_HEIGHT as f32).abs() < 3.0));
    for w in t.x.windows(2) {
        assert!((w[1] - w[0] - TERRAIN_STEP).abs() < 1e-5);
    }
    assert_eq!(t, Terrain::generate(&mut SplitMix64::new(4), false));
    let hard = Terrain::generate(&mut SplitMix64::new(4), true);
    assert!(!hard.obstacles.is_empty(), "hardcore courses have stumps, stairs or pits");
}

#[test]
fn copies_in_parallel_match_copies_one_by_one() {
    let rapier = crate::EnvOptions { walker_engine: Some(crate::WalkerEngine::Rapier), ..Default::default() };
    let mut venv = crate::VecEnv::with_options("bipedal-walker", rapier, 4, Some(100), 2, 8).unwrap();
    let mut singles: Vec<_> = (0..4u64)
        .map(|i| {
            let mut env = TimeLimit::new(Box::new(BipedalWalker::new(false)), Some(100));
            let mut obs = vec![0.0; OBS_DIM];
            env.reset(crate::vec_env::episode_seed(8, i, 0), &mut obs);
            (env, obs)
        })
        .collect();
    let mut running = [true; 4];
    for t in 0..150 {
        let actions: Vec<f32> = (0..16).map(|i| ((t * 13 + i * 7) % 21) as f32 / 10.0 - 1.0).collect();
        let step = venv.step(&actions).clone();
        for (i, (env, obs)) in singles.iter_mut().enumerate() {
            if !running[i] {
                continue;
            }
            let s = env.step(&actions[4 * i..4 * i + 4], obs);
            assert_eq!(&step.next_obs[OBS_DIM * i..OBS_DIM * (i + 1)], &obs[..]);
            assert_eq!((step.reward[i], step.terminated[i]), (s.reward, s.terminated));
            running[i] = !(s.terminated || s.truncated);
        }
    }
}
