//! The integration tests, one binary (each test binary costs a minute of compiling and linking
//! on two cores): the whole CLI, the GPU backend against the CPU, gradients against finite
//! differences, learning, the schedules, rollouts, results tables, and runs that survive stops.
//!
//! What each cargo feature adds (the README's test command builds them all):
//! - none: the modules below but those a feature adds, on MountainCar, the rapier walker and
//!   the CPU; `cli` checks that Hopper and the MuJoCo suite say how to get them.
//! - `gpu` (a default): `gpu` (every kernel family against the CPU, whole updates, naga's view
//!   of the shaders), and the tests of `cli`, `grid` and `resume` that need the GPU backend.
//! - `mujoco`: `locomotion` (the five `-v5` environments replayed against Gymnasium), and
//!   Hopper's runs in `cli` and `resume`.
//! - `box2d`: `walker` (the Box2D walker step for step against Gymnasium's).

mod common;

mod cli;
mod features;
mod finetune;
mod gpu;
mod gradients;
mod grid;
mod hostile;
mod layout;
mod learning;
mod locomotion;
mod methods;
mod parity;
mod published;
mod render;
mod results;
mod resume;
mod rollout;
mod table;
mod walker;
