//! BipedalWalker-v3 and its hardcore variant, built to Gymnasium's `bipedal_walker.py` definition:
//! its constants ([`definition`]), the course its generator draws ([`Course`]), what an engine
//! reads off the walker and how that becomes the observation and reward, the frame it draws, and
//! the heuristic controller Gymnasium ships. Two engines run it: rapier2d ([`BipedalWalker`], pure
//! Rust, whose behaviour is shown by tests: the heuristic walks) and, with the `box2d` feature,
//! Box2D itself (`box2d::BipedalWalker`, step for step Gymnasium's).

#[cfg(feature = "box2d")]
pub mod box2d;
mod course;
pub mod definition;
mod heuristic;
mod rapier;
mod reading;

use crate::EnvSpec;
use definition as gym;

pub(crate) use course::sign;
pub use course::{Course, CourseRandom};
pub use heuristic::Heuristic;
pub use rapier::{BipedalWalker, Terrain};
pub(crate) use reading::{draw, Reading};

/// Observation: hull angle, angular velocity, x and y velocity, then per leg hip angle and speed,
/// knee angle and speed, ground contact; then 10 lidar fractions.
pub const OBS_DIM: usize = 24;
/// Action: hip and knee torques of leg 1, then of leg 2, each in [-1, 1].
pub const ACT_DIM: usize = 4;
/// The forward position beyond which the course is finished.
pub const FINISH_X: f32 = gym::FINISH_X as f32;
/// BipedalWalker-v3's (or with `hardcore`, BipedalWalkerHardcore-v3's) spec, whichever engine
/// runs it.
pub(crate) fn spec(hardcore: bool) -> EnvSpec {
    let pi = std::f32::consts::PI;
    let mut obs_low = vec![-pi, -5.0, -5.0, -5.0, -pi, -5.0, -pi, -5.0, -0.0, -pi, -5.0, -pi, -5.0, -0.0];
    let mut obs_high = vec![pi, 5.0, 5.0, 5.0, pi, 5.0, pi, 5.0, 5.0, pi, 5.0, pi, 5.0, 5.0];
    obs_low.extend([-1.0; 10]);
    obs_high.extend([1.0; 10]);
    let env = if hardcore { crate::EnvId::BipedalWalkerHardcore } else { crate::EnvId::BipedalWalker };
    EnvSpec {
        env,
        obs_low,
        obs_high,
        act_low: vec![-1.0; ACT_DIM],
        act_high: vec![1.0; ACT_DIM],
        max_episode_steps: env.max_episode_steps(),
        position_columns: Vec::new(),
    }
}
