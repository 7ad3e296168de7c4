//! Batched environments for `iterdiayn-gpu`.
//!
//! Every environment implements [`Env`]: reset with a seed, step with `terminated` kept apart from
//! `truncated`, and a [`EnvSpec`] that states its observation and action bounds. [`VecEnv`] steps
//! many copies in parallel on a thread pool; a seed gives the same trajectories whatever the
//! number of threads.
#![warn(missing_docs)]

pub mod bipedal_walker;
#[cfg(feature = "mujoco")]
pub mod locomotion;
mod mountain_car;
pub mod numpy_rng;
mod registry;
mod rng;
mod vec_env;

pub use mountain_car::MountainCarContinuous;
pub use registry::{EnvId, MUJOCO_VERSION, PYBOX2D_SOURCE_VERSION, RAPIER2D_VERSION, WALKER_ENGINE};
pub use rng::SplitMix64;
pub use vec_env::{episode_seed, CopyState, VecEnv, VecStep};

/// Errors raised by this crate.
#[derive(Debug, thiserror::Error)]
pub enum EnvError {
    /// The environment name is not one this build knows.
    #[error("unknown environment '{name}'; known environments: {known}")]
    Unknown {
        /// The name that was asked for.
        name: String,
        /// The names that would have worked, comma separated.
        known: String,
    },
    /// The environment exists but this build leaves it out.
    #[error("{0}")]
    NotBuilt(String),
    /// A setting of the vectorised environment is impossible.
    #[error("{0}")]
    Invalid(String),
}

/// What an environment is: its name, sizes, bounds and default episode length.
#[derive(Debug, Clone, PartialEq)]
pub struct EnvSpec {
    /// Which environment this is.
    pub env: EnvId,
    /// Lower bound of each observation value.
    pub obs_low: Vec<f32>,
    /// Upper bound of each observation value.
    pub obs_high: Vec<f32>,
    /// Lower bound of each action value.
    pub act_low: Vec<f32>,
    /// Upper bound of each action value.
    pub act_high: Vec<f32>,
    /// The episode length after which an episode is truncated.
    pub max_episode_steps: usize,
    /// The observation's columns that hold where the body stands (x, then y where it moves over
    /// the plane); empty where the observation leaves its position out.
    pub position_columns: Vec<usize>,
}

impl EnvSpec {
    /// The short name used on the command line, e.g. `mountain-car`.
    pub fn name(&self) -> &'static str {
        self.env.name()
    }
    /// The published identifier, e.g. `MountainCarContinuous-v0`.
    pub fn id(&self) -> &'static str {
        self.env.published_id()
    }
    /// Number of observation values.
    pub fn obs_dim(&self) -> usize {
        self.obs_low.len()
    }
    /// Number of action values.
    pub fn act_dim(&self) -> usize {
        self.act_low.len()
    }

    /// Map rows of actions in [-1, 1] (a tanh policy's range) onto the action bounds.
    pub fn scale_actions(&self, unit: &[f32]) -> Vec<f32> {
        let ad = self.act_dim();
        unit.iter()
            .enumerate()
            .map(|(i, &a)| {
                let (lo, hi) = (self.act_low[i % ad], self.act_high[i % ad]);
                lo + (a + 1.0) * 0.5 * (hi - lo)
            })
            .collect()
    }
}

/// The outcome of one step besides the observation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Step {
    /// The environment's reward for the step.
    pub reward: f64,
    /// The episode ended inside the task (goal reached, fall): do not bootstrap past it.
    pub terminated: bool,
    /// The episode was cut by the step limit: the state is not terminal.
    pub truncated: bool,
}

/// A shape of a [`Scene`], in world coordinates (metres, y up).
#[derive(Debug, Clone, PartialEq)]
pub enum Shape {
    /// A filled polygon.
    Polygon(Vec<[f64; 2]>),
    /// A rod from `a` to `b` of `radius`, with round ends (a capsule seen from the side).
    Capsule {
        /// One end's centre.
        a: [f64; 2],
        /// The other end's centre.
        b: [f64; 2],
        /// Half the rod's thickness.
        radius: f64,
    },
    /// A line one pixel wide.
    Line {
        /// Start.
        a: [f64; 2],
        /// End.
        b: [f64; 2],
    },
    /// The ground's surface as a polyline, filled below down to the view's bottom.
    Ground(Vec<[f64; 2]>),
}

/// What a shape of a [`Scene`] shows, which a drawing colours it by.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Part {
    /// The ground.
    Ground,
    /// Obstacles on the ground (stumps, steps).
    Obstacle,
    /// The main body: the walker's hull, Hopper's torso, the car.
    Body,
    /// A limb on the near side (the walker's first leg, Hopper's leg).
    Limb,
    /// A limb on the far side (the walker's second leg).
    FarLimb,
    /// A sensor ray (the walker's lidar).
    Ray,
    /// A marker (the car's goal flag).
    Flag,
}

/// What a frame of an environment shows, drawn from the simulator's own state.
#[derive(Debug, Clone, PartialEq)]
pub struct Scene {
    /// The shapes, back to front.
    pub shapes: Vec<(Part, Shape)>,
    /// The part of the world in view: left x, bottom y, width and height, in metres.
    pub view: [f64; 4],
    /// Simulated seconds per environment step.
    pub step_seconds: f64,
}

/// What [`Env::unstable`] means, in words for a message: what the physics found and did.
pub const UNSTABLE_WHY: &str = "a value of its state was not finite or past 1e10, and MuJoCo reset it";

/// One copy of an environment.
pub trait Env: Send {
    /// The environment's sizes and bounds.
    fn spec(&self) -> &EnvSpec;
    /// Start a new episode from `seed`, writing the first observation into `obs`.
    fn reset(&mut self, seed: u64, obs: &mut [f32]);
    /// Apply `action` (clipped to the action bounds by the environment) and write the next
    /// observation into `obs`. `truncated` is never set here: [`TimeLimit`] adds it.
    fn step(&mut self, action: &[f32], obs: &mut [f32]) -> Step;
    /// How far forward the agent is (the car's position, the walker's hull x).
    fn forward_position(&self) -> f64;
    /// Where the body stands on the ground, (x, y) in metres: what coverage counts. Bodies that
    /// move along one axis give (x, 0).
    fn ground_position(&self) -> [f64; 2] {
        [self.forward_position(), 0.0]
    }
    /// What the current state looks like, for a video of the episode.
    fn scene(&self) -> Scene;
    /// Whether the physics met a state it could not simulate (a value not finite or past its own
    /// bounds) in the current episode and reset itself, so that the episode's observations since
    /// are not the environment's. MuJoCo's bodies can; the others never do.
    fn unstable(&self) -> bool {
        false
    }
}

/// A hand-written controller of an environment.
pub trait Controller: Send {
    /// The action for the observation `obs` (the one the previous action led to).
    fn act(&mut self, obs: &[f32], action: &mut [f32]);
}

/// The classic hand-written controller of environment `name`, where one exists.
pub fn heuristic(name: &str) -> Option<Box<dyn Controller>> {
    match name {
        "bipedal-walker" | "BipedalWalker-v3" | "bipedal-walker-hardcore" | "BipedalWalkerHardcore-v3" => {
            Some(Box::new(bipedal_walker::Heuristic::default()))
        }
        "mountain-car" | "MountainCarContinuous-v0" => Some(Box::new(mountain_car::PumpEnergy)),
        _ => None,
    }
}

/// Wraps an environment and truncates its episodes after `limit` steps.
pub struct TimeLimit {
    inner: Box<dyn Env>,
    limit: usize,
    elapsed: usize,
}

impl TimeLimit {
    /// Truncate `inner` after `limit` steps (`None`: its spec's default).
    pub fn new(inner: Box<dyn Env>, limit: Option<usize>) -> Self {
        let limit = limit.unwrap_or(inner.spec().max_episode_steps);
        Self { inner, limit, elapsed: 0 }
    }
    /// Steps taken in the current episode.
    pub fn elapsed(&self) -> usize {
        self.elapsed
    }
}

impl Env for TimeLimit {
    fn spec(&self) -> &EnvSpec {
        self.inner.spec()
    }
    fn reset(&mut self, seed: u64, obs: &mut [f32]) {
        self.elapsed = 0;
        self.inner.reset(seed, obs);
    }
    fn forward_position(&self) -> f64 {
        self.inner.forward_position()
    }
    fn ground_position(&self) -> [f64; 2] {
        self.inner.ground_position()
    }

    fn scene(&self) -> Scene {
        self.inner.scene()
    }
    fn unstable(&self) -> bool {
        self.inner.unstable()
    }
    fn step(&mut self, action: &[f32], obs: &mut [f32]) -> Step {
        let mut step = self.inner.step(action, obs);
        self.elapsed += 1;
        step.truncated = !step.terminated && self.elapsed >= self.limit;
        step
    }
}

/// The physics engines BipedalWalker can run on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WalkerEngine {
    /// rapier2d, pure Rust (every build).
    Rapier,
    /// The Box2D that Gymnasium runs (builds with the `box2d` feature).
    Box2d,
}

/// Settings of an environment beyond its name.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct EnvOptions {
    /// Scale of the noise added to the start state (default: the environment's own).
    pub reset_noise: Option<f64>,
    /// The walker's engine (default: Box2D where it is built, rapier otherwise).
    pub walker_engine: Option<WalkerEngine>,
    /// Keep the root's x (and y) in the MuJoCo suite's observations (Gymnasium's
    /// `exclude_current_positions_from_observation=False`).
    pub include_positions: bool,
    /// Leave Ant's and Humanoid's contact forces out of their observations.
    pub no_contact_forces: bool,
    /// Let Ant, Walker2d and Humanoid run on when unhealthy (Gymnasium's
    /// `terminate_when_unhealthy=False`); the healthy reward is still paid only while healthy.
    pub no_termination: bool,
}

/// Make one copy of the environment called `name` (its short name or its published id).
pub fn make(name: &str) -> Result<Box<dyn Env>, EnvError> {
    make_with(name, EnvOptions::default())
}

/// Make one copy of `name` with `options`.
pub fn make_with(name: &str, options: EnvOptions) -> Result<Box<dyn Env>, EnvError> {
    EnvId::named(name)?.make(options)
}

/// The spec of the environment called `name`, without keeping a copy of it.
pub fn spec(name: &str) -> Result<EnvSpec, EnvError> {
    spec_with(name, EnvOptions::default())
}

/// The spec of `name` made with `options` (whose observation they may change).
pub fn spec_with(name: &str, options: EnvOptions) -> Result<EnvSpec, EnvError> {
    EnvId::named(name)?.spec(options)
}

#[cfg(all(test, not(feature = "mujoco")))]
mod tests {
    #[test]
    fn hopper_without_the_feature_says_how_to_get_it() {
        let err = super::make("hopper").err().expect("hopper is not built").to_string();
        assert!(err.contains("scripts/setup-mujoco.sh") && err.contains("--features mujoco"), "{err}");
    }
}

#[cfg(test)]
mod engine_tests {
    use super::*;

    #[test]
    fn the_recorded_engine_versions_are_those_built() {
        let root = concat!(env!("CARGO_MANIFEST_DIR"), "/..");
        let lock = std::fs::read_to_string(format!("{root}/Cargo.lock")).unwrap();
        let locked = |name: &str| {
            let at = lock.find(&format!("name = \"{name}\"\nversion = \"")).unwrap_or_else(|| panic!("{name} locked"));
            let rest = &lock[at..];
            rest.lines().nth(1).unwrap().trim_start_matches("version = ").trim_matches('"').to_string()
        };
        assert_eq!(locked("rapier2d"), RAPIER2D_VERSION);
        assert!(locked("mujoco-rs").ends_with(&format!("+mj-{MUJOCO_VERSION}")));
        let setup = std::fs::read_to_string(format!("{root}/scripts/setup-box2d.sh")).unwrap();
        assert!(setup.contains(&format!("\"box2d=={PYBOX2D_SOURCE_VERSION}\"")));
        assert_eq!(EnvId::Hopper.engine(), "MuJoCo 3.17.0");
        assert!(EnvId::BipedalWalker.engine().contains(if cfg!(feature = "box2d") { "Box2D" } else { "rapier2d" }));
    }

    #[test]
    fn the_walker_runs_on_the_engine_asked_for() {
        let rapier = EnvOptions { walker_engine: Some(WalkerEngine::Rapier), ..Default::default() };
        let (mut asked, mut default) = ([0.0f32; 24], [0.0f32; 24]);
        make_with("bipedal-walker", rapier).unwrap().reset(3, &mut asked);
        make("bipedal-walker").unwrap().reset(3, &mut default);
        // The two engines start from different poses; without Box2D the default is rapier.
        assert_eq!(asked == default, !cfg!(feature = "box2d"), "{asked:?} against {default:?}");
        let box2d = EnvOptions { walker_engine: Some(WalkerEngine::Box2d), ..Default::default() };
        match make_with("bipedal-walker-hardcore", box2d) {
            Ok(env) => assert!(cfg!(feature = "box2d") && env.spec().max_episode_steps == 2000),
            Err(e) => assert!(!cfg!(feature = "box2d") && e.to_string().contains("scripts/setup-box2d.sh"), "{e}"),
        }
    }
}
