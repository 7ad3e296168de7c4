//! The integration tests, one binary (each test binary costs a minute of compiling and linking
//! on two cores): the whole CLI, the GPU backend against the CPU, gradients against finite
//! differences, learning, the schedules, rollouts, results tables, and runs that survive stops.

mod common;

mod cli;
mod features;
mod finetune;
mod gpu;
mod gradients;
mod grid;
mod hostile;
mod learning;
// The MuJoCo suite (with --features mujoco).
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
