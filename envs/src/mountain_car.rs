//! MountainCarContinuous-v0 as Gymnasium defines it (`continuous_mountain_car.py`).

use crate::{Env, EnvSpec, Part, Scene, Shape, SplitMix64, Step};

const MIN_POSITION: f64 = -1.2;
const MAX_POSITION: f64 = 0.6;
const MAX_SPEED: f64 = 0.07;
const GOAL_POSITION: f64 = 0.45;
const GOAL_VELOCITY: f64 = 0.0;
const POWER: f64 = 0.0015;

/// A car in a valley that must build momentum to reach the hilltop at x = 0.45.
///
/// Observation `[position, velocity]`, action `[force]` in [-1, 1]. Reward −0.1·a² per step and
/// +100 on reaching the goal (which terminates); 999 steps at most.
pub struct MountainCarContinuous {
    spec: EnvSpec,
    // Gymnasium stores the state as float32 between steps and computes in float64.
    position: f32,
    velocity: f32,
}

impl MountainCarContinuous {
    /// A car at the valley floor; call [`Env::reset`] before stepping.
    pub fn new() -> Self {
        Self {
            spec: EnvSpec {
                env: crate::EnvId::MountainCar,
                obs_low: vec![MIN_POSITION as f32, -MAX_SPEED as f32],
                obs_high: vec![MAX_POSITION as f32, MAX_SPEED as f32],
                act_low: vec![-1.0],
                act_high: vec![1.0],
                max_episode_steps: crate::EnvId::MountainCar.max_episode_steps(),
                position_columns: vec![0],
            },
            position: -0.5,
            velocity: 0.0,
        }
    }

    /// The current `(position, velocity)`.
    pub fn state(&self) -> (f32, f32) {
        (self.position, self.velocity)
    }

    /// Put the car at a chosen state (for tests and demonstrations).
    pub fn set_state(&mut self, position: f32, velocity: f32) {
        self.position = position;
        self.velocity = velocity;
    }

    fn write_obs(&self, obs: &mut [f32]) {
        obs[0] = self.position;
        obs[1] = self.velocity;
    }
}

impl Default for MountainCarContinuous {
    fn default() -> Self {
        Self::new()
    }
}

impl Env for MountainCarContinuous {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn reset(&mut self, seed: u64, obs: &mut [f32]) {
        let mut rng = SplitMix64::new(seed);
        self.position = rng.uniform(-0.6, -0.4) as f32;
        self.velocity = 0.0;
        self.write_obs(obs);
    }

    fn step(&mut self, action: &[f32], obs: &mut [f32]) -> Step {
        let force = (action[0] as f64).clamp(-1.0, 1.0);
        let mut position = self.position as f64;
        let mut velocity = self.velocity as f64;
        velocity += force * POWER - 0.0025 * (3.0 * position).cos();
        velocity = velocity.clamp(-MAX_SPEED, MAX_SPEED);
        position += velocity;
        position = position.clamp(MIN_POSITION, MAX_POSITION);
        if position == MIN_POSITION && velocity < 0.0 {
            velocity = 0.0;
        }
        let terminated = position >= GOAL_POSITION && velocity >= GOAL_VELOCITY;
        // Gymnasium squares the unclipped action in the cost.
        let mut reward = if terminated { 100.0 } else { 0.0 };
        reward -= (action[0] as f64).powi(2) * 0.1;
        self.position = position as f32;
        self.velocity = velocity as f32;
        self.write_obs(obs);
        Step { reward, terminated, truncated: false }
    }

    fn forward_position(&self) -> f64 {
        self.position as f64
    }

    /// The hill `0.45·sin(3x) + 0.55`, the car on it tilted to its slope, and the goal flag
    /// (Gymnasium's drawing, in world units: a car of 0.12 × 0.06 on wheels).
    fn scene(&self) -> Scene {
        let height = |x: f64| 0.45 * (3.0 * x).sin() + 0.55;
        let (lo, hi) = (MIN_POSITION, MAX_POSITION);
        let hill: Vec<[f64; 2]> =
            (0..=100).map(|i| lo + (hi - lo) * i as f64 / 100.0).map(|x| [x, height(x)]).collect();
        let x = self.position as f64;
        let angle = (1.35 * (3.0 * x).cos()).atan();
        let (c, s) = (angle.cos(), angle.sin());
        let (w, h, clearance) = (0.12, 0.06, 0.03);
        let at = |u: f64, v: f64| [x + u * c - (v + clearance) * s, height(x) + u * s + (v + clearance) * c];
        let car = vec![at(-w / 2.0, 0.0), at(w / 2.0, 0.0), at(w / 2.0, h), at(-w / 2.0, h)];
        let wheel = |u: f64| {
            let p = at(u, 0.0);
            Shape::Capsule { a: p, b: p, radius: clearance * 0.8 }
        };
        let (gx, gy) = (GOAL_POSITION, height(GOAL_POSITION));
        let flag = vec![[gx, gy + 0.1], [gx, gy + 0.14], [gx + 0.05, gy + 0.12]];
        Scene {
            shapes: vec![
                (Part::Ground, Shape::Ground(hill)),
                (Part::Flag, Shape::Line { a: [gx, gy], b: [gx, gy + 0.14] }),
                (Part::Flag, Shape::Polygon(flag)),
                (Part::Body, Shape::Polygon(car)),
                (Part::Limb, wheel(-w / 4.0)),
                (Part::Limb, wheel(w / 4.0)),
            ],
            view: [lo, 0.0, hi - lo, 1.2],
            step_seconds: 1.0 / 30.0,
        }
    }
}

/// Push the way the car already moves, so each swing adds energy until it clears the hill.
#[derive(Debug, Clone, Copy, Default)]
pub struct PumpEnergy;

impl crate::Controller for PumpEnergy {
    fn act(&mut self, obs: &[f32], action: &mut [f32]) {
        action[0] = if obs[1] < 0.0 { -1.0 } else { 1.0 };
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Controller;

    #[test]
    fn pumping_energy_reaches_the_goal() {
        let mut env = crate::TimeLimit::new(Box::new(MountainCarContinuous::new()), None);
        let mut obs = [0.0; 2];
        let mut a = [0.0];
        for seed in 0..5 {
            env.reset(seed, &mut obs);
            let mut done = None;
            for t in 0..999 {
                PumpEnergy.act(&obs, &mut a);
                let s = env.step(&a, &mut obs);
                if s.terminated {
                    done = Some(t);
                    break;
                }
            }
            assert!(done.is_some_and(|t| t < 300), "seed {seed}: {done:?}");
        }
    }

    fn stepped(position: f32, velocity: f32, action: f32) -> (MountainCarContinuous, Step) {
        let mut car = MountainCarContinuous::new();
        car.set_state(position, velocity);
        let mut obs = [0.0; 2];
        let step = car.step(&[action], &mut obs);
        assert_eq!(obs, [car.position, car.velocity]);
        (car, step)
    }

    #[test]
    fn one_step_follows_the_published_equations() {
        let (car, step) = stepped(-0.5, 0.01, 0.5);
        let v = 0.01f32 as f64 + 0.5 * 0.0015 - 0.0025 * (3.0 * (-0.5f64)).cos();
        let x = -0.5 + v;
        assert_eq!(car.velocity, v as f32);
        assert_eq!(car.position, x as f32);
        assert!((step.reward - (-0.1 * 0.25)).abs() < 1e-12);
        assert!(!step.terminated && !step.truncated);
    }

    #[test]
    fn speed_is_clipped_and_force_is_clipped_but_cost_is_not() {
        let (car, step) = stepped(-0.5, 0.0699, 5.0);
        assert_eq!(car.velocity, 0.07);
        assert!((step.reward - (-0.1 * 25.0)).abs() < 1e-9);
        let (car2, _) = stepped(-0.5, 0.0, 1.0);
        let (car3, _) = stepped(-0.5, 0.0, 5.0);
        assert_eq!(car2.state(), car3.state());
    }

    #[test]
    fn left_wall_zeroes_negative_velocity() {
        let (car, _) = stepped(-1.19, -0.05, -1.0);
        assert_eq!(car.position, -1.2);
        assert_eq!(car.velocity, 0.0);
    }

    #[test]
    fn goal_needs_position_and_non_negative_velocity() {
        let (_, step) = stepped(0.44, 0.02, 0.0);
        assert!(step.terminated);
        assert!((step.reward - 100.0).abs() < 1e-12);
        // Past the goal line but moving back: not terminated.
        let (car, step) = stepped(0.5, -0.01, 0.0);
        assert!(car.position >= 0.45 && car.velocity < 0.0);
        assert!(!step.terminated);
    }

    #[test]
    fn reset_draws_the_start_from_the_published_range() {
        let mut car = MountainCarContinuous::new();
        let mut obs = [0.0; 2];
        let mut seen = Vec::new();
        for seed in 0..200 {
            car.reset(seed, &mut obs);
            assert!((-0.6..-0.4).contains(&obs[0]), "{obs:?}");
            assert_eq!(obs[1], 0.0);
            seen.push(obs[0]);
        }
        seen.sort_by(f32::total_cmp);
        assert!(seen[0] < -0.58 && seen[199] > -0.42, "start positions do not spread over the range");
        car.reset(7, &mut obs);
        let first = obs;
        car.reset(7, &mut obs);
        assert_eq!(first, obs);
    }

    #[test]
    fn time_limit_truncates_at_999_without_terminating() {
        let mut env = crate::TimeLimit::new(Box::new(MountainCarContinuous::new()), None);
        let mut obs = [0.0; 2];
        env.reset(3, &mut obs);
        for t in 1..=999 {
            let step = env.step(&[0.0], &mut obs);
            assert!(!step.terminated);
            assert_eq!(step.truncated, t == 999, "step {t}");
        }
    }
}
