//! Every environment this crate defines, named once: its short name and published id, the engine
//! it runs on, whether this build has it, and how to make it.

use std::fmt;

use crate::{bipedal_walker, Env, EnvError, EnvOptions, EnvSpec, MountainCarContinuous, WalkerEngine};

/// An environment this crate defines.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum EnvId {
    /// BipedalWalker-v3.
    BipedalWalker,
    /// BipedalWalkerHardcore-v3.
    BipedalWalkerHardcore,
    /// Hopper-v3.
    Hopper,
    /// MountainCarContinuous-v0.
    MountainCar,
    /// HalfCheetah-v5.
    HalfCheetah,
    /// Ant-v5.
    Ant,
    /// Walker2d-v5.
    Walker2d,
    /// Swimmer-v5.
    Swimmer,
    /// Humanoid-v5.
    Humanoid,
}

/// Each environment with its short name (`--env`), its published id and the step limit of its
/// registration: the one place any of them is written.
const NAMES: [(EnvId, &str, &str, usize); 9] = [
    (EnvId::BipedalWalker, "bipedal-walker", "BipedalWalker-v3", 1600),
    (EnvId::BipedalWalkerHardcore, "bipedal-walker-hardcore", "BipedalWalkerHardcore-v3", 2000),
    (EnvId::Hopper, "hopper", "Hopper-v3", 1000),
    (EnvId::MountainCar, "mountain-car", "MountainCarContinuous-v0", 999),
    (EnvId::HalfCheetah, "half-cheetah", "HalfCheetah-v5", 1000),
    (EnvId::Ant, "ant", "Ant-v5", 1000),
    (EnvId::Walker2d, "walker2d", "Walker2d-v5", 1000),
    (EnvId::Swimmer, "swimmer", "Swimmer-v5", 1000),
    (EnvId::Humanoid, "humanoid", "Humanoid-v5", 1000),
];

/// The engine BipedalWalker runs on in this build: where the `box2d` feature is built, the Box2D 2.3
/// that PyPI's `box2d` 2.3.10 (and so Gymnasium) runs; rapier2d otherwise.
pub const WALKER_ENGINE: &str = if cfg!(feature = "box2d") { "Box2D 2.3, as PyPI's box2d 2.3.10" } else { "rapier2d" };

/// The versions of the engines this crate builds against (checked against Cargo.lock and the
/// setup scripts by a test), for the record of what made a run.
pub const RAPIER2D_VERSION: &str = "0.36.1";
/// MuJoCo's version, as mujoco-rs 7.0.0+mj-3.17.0 binds it.
pub const MUJOCO_VERSION: &str = "3.17.0";
/// The pybox2d release whose C++ Box2D source scripts/setup-box2d.sh fetches.
pub const PYBOX2D_SOURCE_VERSION: &str = "2.3.2";

impl EnvId {
    /// Every environment, in `--help`'s order.
    pub const ALL: [EnvId; 9] = {
        let mut all = [EnvId::BipedalWalker; 9];
        let mut i = 0;
        while i < NAMES.len() {
            all[i] = NAMES[i].0;
            i += 1;
        }
        all
    };

    /// The MuJoCo locomotion suite (Gymnasium's `-v5`), in `--help`'s order.
    pub const MUJOCO_SUITE: [EnvId; 5] =
        [EnvId::HalfCheetah, EnvId::Ant, EnvId::Walker2d, EnvId::Swimmer, EnvId::Humanoid];

    fn entry(self) -> &'static (EnvId, &'static str, &'static str, usize) {
        NAMES.iter().find(|(env, ..)| *env == self).expect("every environment is named")
    }

    /// The short name (`--env`), e.g. `mountain-car`.
    pub fn name(self) -> &'static str {
        self.entry().1
    }

    /// The published id, e.g. `MountainCarContinuous-v0`.
    pub fn published_id(self) -> &'static str {
        self.entry().2
    }

    /// The episode length after which its registration truncates an episode.
    pub fn max_episode_steps(self) -> usize {
        self.entry().3
    }

    /// The environment `name` names: its short name or its published id.
    pub fn named(name: &str) -> Result<Self, EnvError> {
        NAMES.iter().find(|(_, short, id, _)| *short == name || *id == name).map(|(env, ..)| *env).ok_or_else(|| {
            EnvError::Unknown {
                name: name.to_string(),
                known: NAMES.iter().map(|(_, short, ..)| *short).collect::<Vec<_>>().join(", "),
            }
        })
    }

    /// Whether it runs on MuJoCo.
    pub fn on_mujoco(self) -> bool {
        self == EnvId::Hopper || self.in_mujoco_suite()
    }

    /// Whether it is one of [`EnvId::MUJOCO_SUITE`].
    pub fn in_mujoco_suite(self) -> bool {
        Self::MUJOCO_SUITE.contains(&self)
    }

    /// Whether its observation holds contact forces (`--contact-forces`).
    pub fn has_contact_forces(self) -> bool {
        matches!(self, EnvId::Ant | EnvId::Humanoid)
    }

    /// Whether an unhealthy state ends its episodes by a rule that `--terminate-when-unhealthy`
    /// can turn off: the suite's bodies with a health rule (Gymnasium's `-v5` keyword).
    pub fn ends_when_unhealthy(self) -> bool {
        matches!(self, EnvId::Ant | EnvId::Walker2d | EnvId::Humanoid)
    }

    /// Whether this build can make it (the MuJoCo ones only with the `mujoco` feature).
    pub fn built(self) -> bool {
        cfg!(feature = "mujoco") || !self.on_mujoco()
    }

    /// The engine it runs on in this build, as `--help` names it.
    pub fn engine_name(self) -> &'static str {
        match self {
            _ if self.on_mujoco() => "MuJoCo 3.17",
            EnvId::MountainCar => "plain Rust",
            _ => WALKER_ENGINE,
        }
    }

    /// The engine it runs on in this build, with its version: what a run's record says made its
    /// environment.
    pub fn engine(self) -> String {
        match self {
            _ if self.on_mujoco() => format!("MuJoCo {MUJOCO_VERSION}"),
            EnvId::MountainCar => "plain Rust".to_string(),
            _ if cfg!(feature = "box2d") => format!("Box2D 2.3 (pybox2d {PYBOX2D_SOURCE_VERSION}'s C++ source)"),
            _ => format!("rapier2d {RAPIER2D_VERSION}"),
        }
    }

    /// Make one copy with `options`.
    pub fn make(self, options: EnvOptions) -> Result<Box<dyn Env>, EnvError> {
        if !self.built() {
            return Err(EnvError::NotBuilt(format!(
                "{} runs on MuJoCo, which this build leaves out: run scripts/setup-mujoco.sh, then build with --features mujoco",
                self.name()
            )));
        }
        #[cfg(feature = "mujoco")]
        if let Some(body) = self.body() {
            let options = crate::locomotion::Options {
                reset_noise: options.reset_noise,
                exclude_current_positions: !options.include_positions,
                contact_forces: !options.no_contact_forces,
                terminate_when_unhealthy: !options.no_termination,
            };
            return Ok(Box::new(crate::locomotion::Locomotion::new(body, options)));
        }
        match self {
            EnvId::MountainCar => Ok(Box::new(MountainCarContinuous::new())),
            EnvId::BipedalWalker => walker(false, options.walker_engine),
            EnvId::BipedalWalkerHardcore => walker(true, options.walker_engine),
            _ => unreachable!("{self:?} is built and made above"),
        }
    }

    /// Its spec when made with `options` (which may change its observation), without keeping a
    /// copy.
    pub fn spec(self, options: EnvOptions) -> Result<EnvSpec, EnvError> {
        Ok(self.make(options)?.spec().clone())
    }

    /// The MuJoCo body it is (the suite's, or Hopper), if it is one.
    #[cfg(feature = "mujoco")]
    pub fn body(self) -> Option<crate::locomotion::Body> {
        use crate::locomotion::Body;
        match self {
            EnvId::HalfCheetah => Some(Body::HalfCheetah),
            EnvId::Ant => Some(Body::Ant),
            EnvId::Walker2d => Some(Body::Walker2d),
            EnvId::Swimmer => Some(Body::Swimmer),
            EnvId::Humanoid => Some(Body::Humanoid),
            EnvId::Hopper => Some(Body::Hopper),
            _ => None,
        }
    }
}

impl fmt::Display for EnvId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for EnvId {
    type Err = EnvError;
    fn from_str(name: &str) -> Result<Self, EnvError> {
        Self::named(name)
    }
}

/// The walker on `engine`, or on this build's default engine (see [`WALKER_ENGINE`]).
fn walker(hardcore: bool, engine: Option<WalkerEngine>) -> Result<Box<dyn Env>, EnvError> {
    match engine {
        Some(WalkerEngine::Rapier) => Ok(Box::new(bipedal_walker::BipedalWalker::new(hardcore))),
        #[cfg(feature = "box2d")]
        Some(WalkerEngine::Box2d) | None => Ok(Box::new(bipedal_walker::box2d::BipedalWalker::new(hardcore))),
        #[cfg(not(feature = "box2d"))]
        None => Ok(Box::new(bipedal_walker::BipedalWalker::new(hardcore))),
        #[cfg(not(feature = "box2d"))]
        Some(WalkerEngine::Box2d) => Err(EnvError::NotBuilt(
            "the Box2D walker is not in this build: run scripts/setup-box2d.sh, then build with --features box2d"
                .into(),
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_environment_is_named_once_and_found_by_either_name() {
        for env in EnvId::ALL {
            assert_eq!(EnvId::named(env.name()).unwrap(), env);
            assert_eq!(EnvId::named(env.published_id()).unwrap(), env);
            assert_eq!(NAMES.iter().filter(|(e, ..)| *e == env).count(), 1, "{env:?}");
        }
        let err = EnvId::named("cartpole").unwrap_err().to_string();
        assert!(err.contains("unknown environment 'cartpole'") && err.contains("mountain-car, half-cheetah"), "{err}");
    }

    #[test]
    fn each_built_environment_says_it_is_itself() {
        for env in EnvId::ALL.into_iter().filter(|e| e.built()) {
            let spec = env.spec(EnvOptions::default()).unwrap();
            assert_eq!(spec.env, env);
            assert_eq!(spec.max_episode_steps, env.max_episode_steps(), "{env:?}");
        }
    }
}
