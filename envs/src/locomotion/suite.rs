//! The definitions: each environment's constants (frame skip, reward weights, health rules,
//! reset noise) and its model, the suite's five as Gymnasium 1.x's `*_v5.py` sets them and Hopper
//! as its `hopper_v3.py` does.

use crate::EnvId;

/// One of the suite's bodies.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Body {
    /// HalfCheetah-v5: a planar runner that never terminates.
    HalfCheetah,
    /// Ant-v5: a four-legged body free in three dimensions.
    Ant,
    /// Walker2d-v5: a planar biped.
    Walker2d,
    /// Swimmer-v5: a three-link swimmer on the x–y plane.
    Swimmer,
    /// Humanoid-v5: a 17-joint humanoid free in three dimensions.
    Humanoid,
    /// Hopper-v3 (the paper's; Gymnasium's v4 computes the same): a planar one-legged hopper.
    Hopper,
}

/// Every body of the suite, in the order `--help` lists them (Hopper, the paper's, apart).
pub const BODIES: [Body; 5] = [Body::HalfCheetah, Body::Ant, Body::Walker2d, Body::Swimmer, Body::Humanoid];

/// How the start state's velocities are perturbed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum VelocityNoise {
    /// U(±scale), as positions are.
    Uniform,
    /// scale · N(0, 1).
    Normal,
}

/// When a state is healthy (an unhealthy one terminates the episode).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Health {
    /// Always: the episode runs to its step limit.
    Always,
    /// `low < qpos[1] < high` and `angle.0 < qpos[2] < angle.1` (the planar walkers: rootz, rooty).
    PlanarZAngle {
        /// The open range of rootz.
        z: (f64, f64),
        /// The open range of rooty.
        angle: (f64, f64),
    },
    /// [`Health::PlanarZAngle`]'s rule, and every qpos past rootz and every qvel inside
    /// ±`state` (Hopper).
    PlanarBounded {
        /// The open bound of qpos[2..] and qvel.
        state: f64,
        /// The open range of rootz.
        z: (f64, f64),
        /// The open range of rooty.
        angle: (f64, f64),
    },
    /// Every qpos and qvel finite and `low ≤ qpos[2] ≤ high` (bounds included).
    FiniteZInclusive {
        /// The closed range of the free joint's z.
        z: (f64, f64),
    },
    /// `low < qpos[2] < high`.
    Z {
        /// The open range of the free joint's z.
        z: (f64, f64),
    },
}

/// What the forward reward differentiates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Progress {
    /// qpos[0], the root's x slide (or free joint x).
    RootX,
    /// The x of body 1's frame (`data.xpos`, as read after the step).
    TorsoX,
    /// The x of the mass-weighted centre of every body's centre of mass.
    MassCentreX,
}

/// The contact forces' cost and observation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Contact {
    /// Not part of the reward or the observation.
    Ignored,
    /// Each of `cfrc_ext` clipped to ±`clip` before it is squared, summed and weighted; the
    /// observation holds the clipped forces of bodies 1.. (Ant).
    Clipped {
        /// The cost's weight.
        weight: f64,
        /// Each force's bound.
        clip: f64,
    },
    /// The weighted sum of squared raw forces, capped at `cap`; the observation holds the raw
    /// forces of bodies 1.. (Humanoid).
    Capped {
        /// The cost's weight.
        weight: f64,
        /// The cost's bound.
        cap: f64,
    },
}

/// Whether the body moves along x (drawn from the side) or over the x–y plane (from above).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Plane {
    /// Along x, seen from the side (x, z).
    Side,
    /// Over x–y, seen from above (x, y).
    Top,
}

/// One environment's definition.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Definition {
    /// Which environment of the registry it is (its names).
    pub env: EnvId,
    /// The model.
    pub xml: &'static str,
    /// The total mass the bodies' masses and inertias are scaled to once the model is compiled
    /// (what the compiler's deprecated `settotalmass` did).
    pub total_mass: Option<f64>,
    /// MuJoCo steps per environment step.
    pub frame_skip: usize,
    /// The forward velocity's weight.
    pub forward_weight: f64,
    /// Σa²'s weight (Humanoid squares `data.ctrl`, the same values).
    pub ctrl_cost_weight: f64,
    /// Paid on each step whose state is healthy.
    pub healthy_reward: f64,
    /// The healthy reward paid on the step that ends unhealthy too: `-v3` pays it on every step
    /// (`is_healthy or terminate_when_unhealthy`), `-v5` only while healthy.
    pub healthy_reward_on_fall: bool,
    /// The health rule.
    pub health: Health,
    /// Gymnasium's default reset noise scale.
    pub reset_noise: f64,
    /// How the start velocities are perturbed.
    pub velocity_noise: VelocityNoise,
    /// The leading qpos entries `exclude_current_positions_from_observation` leaves out.
    pub position_dims: usize,
    /// Observed velocities clipped to ± this (Walker2d).
    pub velocity_clip: Option<f64>,
    /// What the forward reward differentiates.
    pub progress: Progress,
    /// The contact forces' part.
    pub contact: Contact,
    /// cinert, cvel and qfrc_actuator (past the free joint) in the observation (Humanoid).
    pub body_dynamics: bool,
    /// How the body moves and is drawn.
    pub plane: Plane,
    /// Bodies drawn as the far side's limbs in a side view.
    pub far_bodies: &'static [usize],
}

impl Body {
    /// The body's definition.
    pub fn definition(self) -> Definition {
        match self {
            Body::HalfCheetah => Definition {
                env: EnvId::HalfCheetah,
                xml: include_str!("../../assets/half_cheetah.xml"),
                total_mass: Some(14.0),
                frame_skip: 5,
                forward_weight: 1.0,
                ctrl_cost_weight: 0.1,
                healthy_reward: 0.0,
                healthy_reward_on_fall: false,
                health: Health::Always,
                reset_noise: 0.1,
                velocity_noise: VelocityNoise::Normal,
                position_dims: 1,
                velocity_clip: None,
                progress: Progress::RootX,
                contact: Contact::Ignored,
                body_dynamics: false,
                plane: Plane::Side,
                far_bodies: &[2, 3, 4],
            },
            Body::Ant => Definition {
                env: EnvId::Ant,
                xml: include_str!("../../assets/ant.xml"),
                total_mass: None,
                frame_skip: 5,
                forward_weight: 1.0,
                ctrl_cost_weight: 0.5,
                healthy_reward: 1.0,
                healthy_reward_on_fall: false,
                health: Health::FiniteZInclusive { z: (0.2, 1.0) },
                reset_noise: 0.1,
                velocity_noise: VelocityNoise::Normal,
                position_dims: 2,
                velocity_clip: None,
                progress: Progress::TorsoX,
                contact: Contact::Clipped { weight: 5e-4, clip: 1.0 },
                body_dynamics: false,
                plane: Plane::Top,
                far_bodies: &[],
            },
            Body::Walker2d => Definition {
                env: EnvId::Walker2d,
                xml: include_str!("../../assets/walker2d.xml"),
                total_mass: None,
                frame_skip: 4,
                forward_weight: 1.0,
                ctrl_cost_weight: 1e-3,
                healthy_reward: 1.0,
                healthy_reward_on_fall: false,
                health: Health::PlanarZAngle { z: (0.8, 2.0), angle: (-1.0, 1.0) },
                reset_noise: 5e-3,
                velocity_noise: VelocityNoise::Uniform,
                position_dims: 1,
                velocity_clip: Some(10.0),
                progress: Progress::RootX,
                contact: Contact::Ignored,
                body_dynamics: false,
                plane: Plane::Side,
                far_bodies: &[5, 6, 7],
            },
            Body::Swimmer => Definition {
                env: EnvId::Swimmer,
                xml: include_str!("../../assets/swimmer.xml"),
                total_mass: None,
                frame_skip: 4,
                forward_weight: 1.0,
                ctrl_cost_weight: 1e-4,
                healthy_reward: 0.0,
                healthy_reward_on_fall: false,
                health: Health::Always,
                reset_noise: 0.1,
                velocity_noise: VelocityNoise::Uniform,
                position_dims: 2,
                velocity_clip: None,
                progress: Progress::RootX,
                contact: Contact::Ignored,
                body_dynamics: false,
                plane: Plane::Top,
                far_bodies: &[],
            },
            Body::Humanoid => Definition {
                env: EnvId::Humanoid,
                xml: include_str!("../../assets/humanoid.xml"),
                total_mass: None,
                frame_skip: 5,
                forward_weight: 1.25,
                ctrl_cost_weight: 0.1,
                healthy_reward: 5.0,
                healthy_reward_on_fall: false,
                health: Health::Z { z: (1.0, 2.0) },
                reset_noise: 1e-2,
                velocity_noise: VelocityNoise::Uniform,
                position_dims: 2,
                velocity_clip: None,
                progress: Progress::MassCentreX,
                contact: Contact::Capped { weight: 5e-7, cap: 10.0 },
                body_dynamics: true,
                plane: Plane::Top,
                far_bodies: &[],
            },
            Body::Hopper => Definition {
                env: EnvId::Hopper,
                xml: include_str!("../../assets/hopper.xml"),
                total_mass: None,
                frame_skip: 4,
                forward_weight: 1.0,
                ctrl_cost_weight: 1e-3,
                healthy_reward: 1.0,
                healthy_reward_on_fall: true,
                health: Health::PlanarBounded { state: 100.0, z: (0.7, f64::INFINITY), angle: (-0.2, 0.2) },
                reset_noise: 5e-3,
                velocity_noise: VelocityNoise::Uniform,
                position_dims: 1,
                velocity_clip: Some(10.0),
                progress: Progress::RootX,
                contact: Contact::Ignored,
                body_dynamics: false,
                plane: Plane::Side,
                far_bodies: &[2],
            },
        }
    }
}
