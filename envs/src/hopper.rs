//! Hopper-v3 on MuJoCo 3.17 (the semantics of Gymnasium's Hopper-v3/v4): frame skip 4, reward
//! forward velocity + 1 − 1e-3·Σa², unhealthy states terminate, 11 observations.

use std::sync::{Arc, OnceLock};

use mujoco_rs::prelude::*;

use crate::{Env, EnvSpec, Part, Scene, Shape, SplitMix64, Step};

/// The model, written here from the published Hopper model's values.
pub const HOPPER_XML: &str = include_str!("../assets/hopper.xml");

const FRAME_SKIP: usize = 4;
const HEALTHY_REWARD: f64 = 1.0;
const CTRL_COST_WEIGHT: f64 = 1e-3;
const HEALTHY_STATE: f64 = 100.0;
const HEALTHY_Z: f64 = 0.7;
const HEALTHY_ANGLE: f64 = 0.2;
const VELOCITY_CLIP: f64 = 10.0;
/// Gymnasium's default reset noise scale.
pub const DEFAULT_RESET_NOISE: f64 = 5e-3;

fn model() -> Arc<MjModel> {
    static MODEL: OnceLock<Arc<MjModel>> = OnceLock::new();
    MODEL
        .get_or_init(|| Arc::new(MjModel::from_xml_string(HOPPER_XML).expect("the bundled Hopper model compiles")))
        .clone()
}

/// One Hopper; copies share the compiled model, each has its own `mjData`.
pub struct Hopper {
    spec: EnvSpec,
    data: MjData<Arc<MjModel>>,
    reset_noise: f64,
    dt: f64,
}

impl Hopper {
    /// A Hopper whose resets add U(±`reset_noise`) to every qpos and qvel.
    pub fn new(reset_noise: f64) -> Self {
        let model = model();
        let dt = model.opt().timestep * FRAME_SKIP as f64;
        let mut high = vec![f32::INFINITY; 11];
        high[5..].fill(VELOCITY_CLIP as f32);
        Self {
            spec: EnvSpec {
                env: crate::EnvId::Hopper,
                obs_low: high.iter().map(|h| -h).collect(),
                obs_high: high,
                act_low: vec![-1.0; 3],
                act_high: vec![1.0; 3],
                max_episode_steps: crate::EnvId::Hopper.max_episode_steps(),
                position_columns: Vec::new(),
            },
            data: MjData::new(model),
            reset_noise,
            dt,
        }
    }

    /// Generalised positions (rootx, rootz, rooty, thigh, leg, foot).
    pub fn qpos(&self) -> &[f64] {
        self.data.qpos()
    }

    /// Generalised velocities.
    pub fn qvel(&self) -> &[f64] {
        self.data.qvel()
    }

    /// Set the state and recompute derived quantities (tests).
    pub fn set_state(&mut self, qpos: &[f64], qvel: &[f64], obs: &mut [f32]) {
        self.data.qpos_mut().copy_from_slice(qpos);
        self.data.qvel_mut().copy_from_slice(qvel);
        self.data.forward();
        self.write_obs(obs);
    }

    /// One raw `mj_step` with the current controls (a physics step, a quarter of an env step):
    /// for measuring MuJoCo's own cost beside the environment's.
    pub fn physics_step(&mut self) {
        self.data.step();
    }

    /// Gymnasium's health test: qpos[2:] and qvel within ±100, z > 0.7, |angle| < 0.2.
    pub fn is_healthy(&self) -> bool {
        let (q, v) = (self.data.qpos(), self.data.qvel());
        let state_ok = q[2..].iter().chain(v).all(|&s| -HEALTHY_STATE < s && s < HEALTHY_STATE);
        state_ok && q[1] > HEALTHY_Z && -HEALTHY_ANGLE < q[2] && q[2] < HEALTHY_ANGLE
    }

    fn write_obs(&self, obs: &mut [f32]) {
        let (q, v) = (self.data.qpos(), self.data.qvel());
        for (o, &x) in obs[..5].iter_mut().zip(&q[1..]) {
            *o = x as f32;
        }
        for (o, &x) in obs[5..].iter_mut().zip(v) {
            *o = x.clamp(-VELOCITY_CLIP, VELOCITY_CLIP) as f32;
        }
    }
}

impl Env for Hopper {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn reset(&mut self, seed: u64, obs: &mut [f32]) {
        let mut rng = SplitMix64::new(seed);
        let s = self.reset_noise;
        self.data.reset();
        for q in self.data.qpos_mut() {
            *q += rng.uniform(-s, s);
        }
        for v in self.data.qvel_mut() {
            *v += rng.uniform(-s, s);
        }
        self.data.forward();
        self.write_obs(obs);
    }

    fn step(&mut self, action: &[f32], obs: &mut [f32]) -> Step {
        let x_before = self.data.qpos()[0];
        for (c, &a) in self.data.ctrl_mut().iter_mut().zip(action) {
            // The model's control range (±1) clamps inside MuJoCo.
            *c = a as f64;
        }
        for _ in 0..FRAME_SKIP {
            self.data.step();
        }
        let forward = (self.data.qpos()[0] - x_before) / self.dt;
        let ctrl_cost = CTRL_COST_WEIGHT * action.iter().map(|&a| (a as f64).powi(2)).sum::<f64>();
        self.write_obs(obs);
        let terminated = !self.is_healthy();
        Step { reward: forward + HEALTHY_REWARD - ctrl_cost, terminated, truncated: false }
    }

    fn forward_position(&self) -> f64 {
        self.data.qpos()[0]
    }

    /// The floor and the four capsules (torso, thigh, leg, foot) where MuJoCo's geom poses have
    /// them, projected on the plane of motion (x, z); the view follows the torso.
    fn scene(&self) -> Scene {
        let model = self.data.model();
        let (pos, mat, size) = (self.data.geom_xpos(), self.data.geom_xmat(), model.geom_size());
        let parts = [Part::Body, Part::FarLimb, Part::Limb, Part::Limb];
        let mut shapes = vec![(Part::Ground, Shape::Ground(vec![[-100.0, 0.0], [100.0, 0.0]]))];
        // Geom 0 is the floor; 1..=4 the capsules, each along its local z axis.
        for (g, part) in (1..pos.len()).zip(parts) {
            let (c, axis, half) = (pos[g], [mat[g][2], mat[g][5], mat[g][8]], size[g][1]);
            let a = [c[0] - half * axis[0], c[2] - half * axis[2]];
            let b = [c[0] + half * axis[0], c[2] + half * axis[2]];
            shapes.push((part, Shape::Capsule { a, b, radius: size[g][0] }));
        }
        let x = self.data.qpos()[0];
        // Marks on the floor every half metre, so that moving forward shows.
        let first = ((x - 2.0) * 2.0).floor() as i64;
        for k in first..first + 12 {
            let m = k as f64 / 2.0;
            shapes.insert(1, (Part::Obstacle, Shape::Line { a: [m, 0.0], b: [m, -0.15] }));
        }
        Scene { shapes, view: [x - 1.5, -0.2, 4.0, 2.0], step_seconds: self.dt }
    }
}
