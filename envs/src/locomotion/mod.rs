//! The MuJoCo environments: the locomotion suite skill discovery is measured on (HalfCheetah,
//! Ant, Walker2d, Swimmer, Humanoid), each as Gymnasium 1.x defines its `-v5`, and the paper's
//! Hopper-v3, on MuJoCo 3.17: the same model, frame skip, observation, reward terms, health rule,
//! reset noise and 1000-step limit.

mod suite;

use std::collections::HashMap;
use std::sync::{Arc, Mutex, OnceLock};

use mujoco_rs::prelude::*;
use mujoco_rs::wrappers::mj_data::MjtWarning;
use mujoco_rs::wrappers::mj_model::MjtGeomBase;

pub use suite::{Body, Contact, Definition, Health, Plane, Progress, VelocityNoise, BODIES};

use crate::{Env, EnvSpec, Part, Scene, Shape, SplitMix64, Step};

/// The options skill-discovery work changes (Gymnasium's keyword arguments of the same names).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Options {
    /// The reset noise scale (None: the environment's default).
    pub reset_noise: Option<f64>,
    /// Leave the root's x (and y, for the bodies that move over the plane) out of the
    /// observation (`exclude_current_positions_from_observation`).
    pub exclude_current_positions: bool,
    /// Put the external contact forces in the observation (Ant's and Humanoid's
    /// `include_cfrc_ext_in_observation`).
    pub contact_forces: bool,
    /// End the episode at the first unhealthy state (`terminate_when_unhealthy`).
    pub terminate_when_unhealthy: bool,
}

impl Default for Options {
    fn default() -> Self {
        Self {
            reset_noise: None,
            exclude_current_positions: true,
            contact_forces: true,
            terminate_when_unhealthy: true,
        }
    }
}

fn model(body: Body) -> Arc<MjModel> {
    static MODELS: OnceLock<Mutex<HashMap<Body, Arc<MjModel>>>> = OnceLock::new();
    let mut models = MODELS.get_or_init(Default::default).lock().unwrap_or_else(|e| e.into_inner());
    models
        .entry(body)
        .or_insert_with(|| {
            let def = body.definition();
            let mut model = MjModel::from_xml_string(def.xml).expect("the bundled models compile");
            if let Some(total) = def.total_mass {
                model.set_totalmass(total);
                MjData::new(&mut model).set_const();
            }
            Arc::new(model)
        })
        .clone()
}

/// One environment of the suite; copies share the compiled model, each has its own `mjData`.
pub struct Locomotion {
    def: Definition,
    spec: EnvSpec,
    data: MjData<Arc<MjModel>>,
    reset_noise: f64,
    skipped: usize,
    contact_forces: bool,
    terminate: bool,
    dt: f64,
    /// The root's (x, y) at each step of the episode so far, for the top view's traced path.
    path: Vec<[f64; 2]>,
}

impl Locomotion {
    /// `body` with `options`.
    pub fn new(body: Body, options: Options) -> Self {
        let def = body.definition();
        let model = model(body);
        let dt = model.opt().timestep * def.frame_skip as f64;
        let data = MjData::new(model.clone());
        let skipped = if options.exclude_current_positions { def.position_dims } else { 0 };
        let contact_forces = options.contact_forces && def.contact != Contact::Ignored;
        let nbody = data.xpos().len();
        let (nq, nv) = (data.qpos().len(), data.qvel().len());
        let mut obs_dim = nq - skipped + nv;
        if def.body_dynamics {
            obs_dim += (nbody - 1) * (10 + 6) + (nv - 6);
        }
        if contact_forces {
            obs_dim += (nbody - 1) * 6;
        }
        let range = model.actuator_ctrlrange();
        // Clipped velocities are bounded; everything else is not.
        let mut obs_high = vec![f32::INFINITY; obs_dim];
        if let Some(clip) = def.velocity_clip {
            obs_high[nq - skipped..nq - skipped + nv].fill(clip as f32);
        }
        let spec = EnvSpec {
            env: def.env,
            obs_low: obs_high.iter().map(|h| -h).collect(),
            obs_high,
            act_low: range.iter().map(|r| r[0] as f32).collect(),
            act_high: range.iter().map(|r| r[1] as f32).collect(),
            max_episode_steps: def.env.max_episode_steps(),
            position_columns: match (skipped, def.plane) {
                (0, Plane::Side) => vec![0],
                (0, Plane::Top) => vec![0, 1],
                _ => Vec::new(),
            },
        };
        let reset_noise = options.reset_noise.unwrap_or(def.reset_noise);
        let terminate = options.terminate_when_unhealthy;
        Self { def, spec, data, reset_noise, skipped, contact_forces, terminate, dt, path: Vec::new() }
    }

    /// The definition this environment follows.
    pub fn definition(&self) -> &Definition {
        &self.def
    }

    /// Generalised positions.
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

    /// The definition's health rule on the current state.
    pub fn is_healthy(&self) -> bool {
        let (q, v) = (self.data.qpos(), self.data.qvel());
        let planar = |z: (f64, f64), angle: (f64, f64)| z.0 < q[1] && q[1] < z.1 && angle.0 < q[2] && q[2] < angle.1;
        match self.def.health {
            Health::Always => true,
            Health::PlanarZAngle { z, angle } => planar(z, angle),
            Health::PlanarBounded { state, z, angle } => {
                q[2..].iter().chain(v).all(|&s| -state < s && s < state) && planar(z, angle)
            }
            Health::FiniteZInclusive { z } => q.iter().chain(v).all(|s| s.is_finite()) && z.0 <= q[2] && q[2] <= z.1,
            Health::Z { z } => z.0 < q[2] && q[2] < z.1,
        }
    }

    /// One raw `mj_step` with the current controls (a physics step, a fraction of an environment
    /// step): for measuring MuJoCo's own cost beside the environment's.
    pub fn physics_step(&mut self) {
        self.data.step();
    }

    fn progress(&self) -> f64 {
        match self.def.progress {
            Progress::RootX => self.data.qpos()[0],
            Progress::TorsoX => self.data.xpos()[1][0],
            Progress::MassCentreX => {
                let mass = self.data.model().body_mass();
                let weighted: f64 = mass.iter().zip(self.data.xipos()).map(|(m, p)| m * p[0]).sum();
                weighted / mass.iter().sum::<f64>()
            }
        }
    }

    fn contact_cost(&self) -> f64 {
        let forces = self.data.cfrc_ext().iter().flatten();
        match self.def.contact {
            Contact::Ignored => 0.0,
            Contact::Clipped { weight, clip } => weight * forces.map(|f| f.clamp(-clip, clip).powi(2)).sum::<f64>(),
            Contact::Capped { weight, cap } => (weight * forces.map(|f| f * f).sum::<f64>()).min(cap),
        }
    }

    /// The observation: qpos (past the skipped positions), qvel (clipped where the definition
    /// clips it), then cinert, cvel and the actuator forces past the free joint (Humanoid), then
    /// the contact forces of bodies 1.. (clipped where the cost clips them).
    fn write_obs(&self, obs: &mut [f32]) {
        let d = &self.data;
        let mut at = 0;
        let mut put = |x: f64| {
            obs[at] = x as f32;
            at += 1;
        };
        let clip = self.def.velocity_clip.unwrap_or(f64::INFINITY);
        d.qpos()[self.skipped..].iter().for_each(|&q| put(q));
        d.qvel().iter().for_each(|&v| put(v.clamp(-clip, clip)));
        if self.def.body_dynamics {
            d.cinert()[1..].iter().flatten().for_each(|&x| put(x));
            d.cvel()[1..].iter().flatten().for_each(|&x| put(x));
            d.qfrc_actuator()[6..].iter().for_each(|&x| put(x));
        }
        if self.contact_forces {
            let clip = match self.def.contact {
                Contact::Clipped { clip, .. } => clip,
                _ => f64::INFINITY,
            };
            d.cfrc_ext()[1..].iter().flatten().for_each(|&f| put(f.clamp(-clip, clip)));
        }
        debug_assert_eq!(at, self.spec.obs_dim());
    }
}

impl Env for Locomotion {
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
        let normal = self.def.velocity_noise == VelocityNoise::Normal;
        for v in self.data.qvel_mut() {
            *v += if normal { s * rng.normal() } else { rng.uniform(-s, s) };
        }
        self.data.forward();
        self.write_obs(obs);
        self.path.clear();
        if self.def.plane == Plane::Top {
            self.path.push(self.ground_position());
        }
    }

    fn step(&mut self, action: &[f32], obs: &mut [f32]) -> Step {
        let before = self.progress();
        for (c, &a) in self.data.ctrl_mut().iter_mut().zip(action) {
            // The model's control range clamps inside MuJoCo; the cost counts the raw action.
            *c = a as f64;
        }
        for _ in 0..self.def.frame_skip {
            self.data.step();
        }
        // Forces of the last step's state (cfrc_ext), which mj_step itself leaves uncomputed, for
        // the bodies whose reward or observation reads them; nothing else does.
        if self.def.contact != Contact::Ignored {
            self.data.rne_post_constraint();
        }
        let forward = self.def.forward_weight * (self.progress() - before) / self.dt;
        let ctrl_cost = self.def.ctrl_cost_weight * action.iter().map(|&a| (a as f64).powi(2)).sum::<f64>();
        self.write_obs(obs);
        let healthy = self.is_healthy();
        // `-v3` pays on the falling step only where that step ends the episode
        // (`is_healthy or terminate_when_unhealthy`).
        let paid = healthy || (self.def.healthy_reward_on_fall && self.terminate);
        let survive = if paid { self.def.healthy_reward } else { 0.0 };
        if self.def.plane == Plane::Top {
            self.path.push(self.ground_position());
        }
        let terminated = !healthy && self.terminate;
        Step { reward: forward + survive - ctrl_cost - self.contact_cost(), terminated, truncated: false }
    }

    fn forward_position(&self) -> f64 {
        self.data.qpos()[0]
    }

    /// MuJoCo counts each time `mj_step` found a position, velocity or acceleration not finite
    /// or past its bound (1e10) and reset the data; `mj_resetData`, which each reset here
    /// calls, sets the counts back to zero.
    fn unstable(&self) -> bool {
        let counts = self.data.warning();
        [MjtWarning::mjWARN_BADQPOS, MjtWarning::mjWARN_BADQVEL, MjtWarning::mjWARN_BADQACC]
            .iter()
            .any(|&w| counts[w as usize].number > 0)
    }

    /// The root's position on the ground: (x, y) for the bodies that move over the plane,
    /// (x, 0) for the planar ones (Gymnasium's `x_position`, `y_position`).
    fn ground_position(&self) -> [f64; 2] {
        let q = self.data.qpos();
        match self.def.plane {
            Plane::Top => [q[0], q[1]],
            Plane::Side => [q[0], 0.0],
        }
    }

    /// Every geom but the floor where MuJoCo's poses have it: from the side (x, z) for the planar
    /// bodies, the view following the root; from above (x, y) for the others, with the path the
    /// root has taken this episode and a 1 m grid (the cells coverage counts).
    fn scene(&self) -> Scene {
        let model = self.data.model();
        let (pos, mat, size) = (self.data.geom_xpos(), self.data.geom_xmat(), model.geom_size());
        let (kinds, owner) = (model.geom_type(), model.geom_bodyid());
        let (u, w) = match self.def.plane {
            Plane::Side => (0, 2),
            Plane::Top => (0, 1),
        };
        let mut body = Vec::new();
        for g in 0..pos.len() {
            let half = match kinds[g] {
                MjtGeomBase::mjGEOM_CAPSULE => size[g][1],
                MjtGeomBase::mjGEOM_SPHERE => 0.0,
                _ => continue,
            };
            let (c, axis) = (pos[g], [mat[g][2], mat[g][5], mat[g][8]]);
            let a = [c[u] - half * axis[u], c[w] - half * axis[w]];
            let b = [c[u] + half * axis[u], c[w] + half * axis[w]];
            let b_id = owner[g] as usize;
            let part = if b_id == 1 {
                Part::Body
            } else if self.def.far_bodies.contains(&b_id) {
                Part::FarLimb
            } else {
                Part::Limb
            };
            body.push((part, Shape::Capsule { a, b, radius: size[g][0] }));
        }
        // Far limbs first, so that the near ones are drawn over them.
        body.sort_by_key(|(part, _)| *part != Part::FarLimb);
        let [x, _] = self.ground_position();
        let mut shapes = Vec::new();
        let view = match self.def.plane {
            Plane::Side => {
                shapes.push((Part::Ground, Shape::Ground(vec![[-100.0, 0.0], [100.0, 0.0]])));
                let first = ((x - 2.0) * 2.0).floor() as i64;
                for k in first..first + 12 {
                    let m = k as f64 / 2.0;
                    shapes.push((Part::Obstacle, Shape::Line { a: [m, 0.0], b: [m, -0.15] }));
                }
                [x - 1.5, -0.2, 4.5, 3.0]
            }
            Plane::Top => {
                let view = top_view(&self.path);
                for k in view[0].floor() as i64..=(view[0] + view[2]).ceil() as i64 {
                    let m = k as f64;
                    shapes.push((Part::Obstacle, Shape::Line { a: [m, view[1]], b: [m, view[1] + view[3]] }));
                }
                for k in view[1].floor() as i64..=(view[1] + view[3]).ceil() as i64 {
                    let m = k as f64;
                    shapes.push((Part::Obstacle, Shape::Line { a: [view[0], m], b: [view[0] + view[2], m] }));
                }
                for pair in self.path.windows(2) {
                    shapes.push((Part::Flag, Shape::Line { a: pair[0], b: pair[1] }));
                }
                view
            }
        };
        shapes.extend(body);
        Scene { shapes, view, step_seconds: self.dt }
    }
}

/// A top view (left, bottom, width, height) at the frame's 3 : 2 that holds the whole path and a
/// margin of 1.5 m, at least 6 m wide.
pub fn top_view(path: &[[f64; 2]]) -> [f64; 4] {
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for p in path {
        for i in 0..2 {
            lo[i] = lo[i].min(p[i]);
            hi[i] = hi[i].max(p[i]);
        }
    }
    if path.is_empty() {
        (lo, hi) = ([0.0; 2], [0.0; 2]);
    }
    let margin = 1.5;
    let width = (hi[0] - lo[0] + 2.0 * margin).max((hi[1] - lo[1] + 2.0 * margin) * 1.5).max(6.0);
    let height = width / 1.5;
    let centre = [(lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0];
    [centre[0] - width / 2.0, centre[1] - height / 2.0, width, height]
}
