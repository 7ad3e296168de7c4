//! What made a run: the program's version and commit, its build features, the environment's
//! engine and version, the device and processor. Written as `provenance.toml` beside a run's
//! `config.toml` when it starts; results tables and figures keep runs of different makings apart,
//! and a resume on a build whose engine differs is refused with the difference named.

use std::path::Path;

use iterdiayn_envs::EnvId;
use serde::{Deserialize, Serialize};

use super::names;
use crate::error::{Error, Result};

/// The file in a run folder that says what made the run.
pub const PROVENANCE_FILE: &str = names::PROVENANCE;

/// What a field of an older run's record reads as when the run wrote none.
pub const UNKNOWN: &str = "unknown";

/// What made a run. Every field of a run written before the record existed reads as "unknown".
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default)]
pub struct Provenance {
    /// The program and its version.
    pub program: String,
    /// The git commit the program was built from.
    pub commit: String,
    /// Whether the files that build the program differed from that commit: "true", "false" or
    /// "unknown" (built outside a git checkout).
    pub dirty: String,
    /// The cargo features built in.
    pub features: Vec<String>,
    /// The environment's engine and its version (rapier2d 0.36.1, Box2D 2.3, MuJoCo 3.17.0, …).
    pub engine: String,
    /// The device the networks ran on, as the backend names itself.
    pub device: String,
    /// What computed the networks' products, which decides their rounding: the CPU's kernel
    /// (`cpu avx512`, `cpu avx2`, `cpu matrixmultiply`) or the GPU adapter (`gpu <name>`).
    pub products: String,
    /// The processor's model name.
    pub processor: String,
}

impl Default for Provenance {
    fn default() -> Self {
        Self {
            program: UNKNOWN.into(),
            commit: UNKNOWN.into(),
            dirty: UNKNOWN.into(),
            features: Vec::new(),
            engine: UNKNOWN.into(),
            device: UNKNOWN.into(),
            products: UNKNOWN.into(),
            processor: UNKNOWN.into(),
        }
    }
}

/// The cargo features of this build.
pub fn features() -> Vec<String> {
    [
        ("gpu", cfg!(feature = "gpu")),
        ("mujoco", cfg!(feature = "mujoco")),
        ("box2d", cfg!(feature = "box2d")),
        ("burn", cfg!(feature = "burn")),
    ]
    .into_iter()
    .filter(|(_, on)| *on)
    .map(|(name, _)| name.to_string())
    .collect()
}

/// The products path in a backend's name: `cpu (2 GEMM threads, avx2 products)` is `cpu avx2`,
/// `gpu (NVIDIA H100, Vulkan, DiscreteGpu)` is `gpu NVIDIA H100`.
fn products_of(device: &str) -> String {
    let inside = device.split_once('(').map_or("", |(_, rest)| rest.trim_end_matches(')'));
    let parts: Vec<&str> = inside.split(", ").collect();
    match device.split_whitespace().next() {
        Some("cpu") => match parts.iter().find_map(|p| p.strip_suffix(" products")) {
            Some(kernel) => format!("cpu {kernel}"),
            None => "cpu".into(),
        },
        Some("gpu") => format!("gpu {}", parts.first().unwrap_or(&"")),
        _ => device.to_string(),
    }
}

/// The processor's model name, as Linux's /proc/cpuinfo gives it.
fn processor() -> String {
    std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|info| {
            info.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split_once(':'))
                .map(|(_, v)| v.trim().to_string())
        })
        .unwrap_or_else(|| UNKNOWN.into())
}

impl Provenance {
    /// What makes a run of `env` on `device` in this build, now.
    pub fn now(env: EnvId, device: &str) -> Self {
        Self {
            program: format!("iterdiayn-gpu {}", env!("CARGO_PKG_VERSION")),
            commit: env!("ITERDIAYN_COMMIT").into(),
            dirty: env!("ITERDIAYN_DIRTY").into(),
            features: features(),
            engine: env.engine(),
            device: device.into(),
            products: products_of(device),
            processor: processor(),
        }
    }

    /// The record in run folder `dir`: "unknown" throughout for a run that has none (written
    /// before the record existed), an error for one that cannot be read.
    pub fn load(dir: &Path) -> Result<Self> {
        let path = dir.join(PROVENANCE_FILE);
        match crate::files::read_text(&path) {
            Ok(text) => toml::from_str(&text).map_err(|e| {
                Error::Config(format!(
                    "{} is not a record this version reads: {}",
                    path.display(),
                    crate::error::toml_reason(&e)
                ))
            }),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(Self::default()),
            Err(e) => Err(Error::io("read", &path)(e)),
        }
    }

    /// Write the record into run folder `dir`.
    pub fn write(&self, dir: &Path) -> Result<()> {
        let text = toml::to_string(self).map_err(|e| Error::Config(format!("cannot write {PROVENANCE_FILE}: {e}")))?;
        let header = "# What made this run: the program, its commit and build, the environment's engine, the device.\n";
        super::write_atomic(&dir.join(PROVENANCE_FILE), format!("{header}{text}").as_bytes())
    }

    /// What a run's future depends on besides its settings: the environment's engine (a walker
    /// on rapier and one on Box2D are other simulations). An older run's "unknown" fits any.
    pub fn resumable_on(&self, now: &Provenance) -> std::result::Result<(), String> {
        if self.engine != UNKNOWN && self.engine != now.engine {
            return Err(format!(
                "it was trained with its environment on {}, and this build runs it on {} (features built: {}; the run's: {})",
                self.engine,
                now.engine,
                list(&now.features),
                list(&self.features)
            ));
        }
        Ok(())
    }

    /// Whether the run in `dir` (of environment `env`) can be resumed by this build: an error
    /// naming both engines when its record says another made its environment.
    pub fn check_resume(dir: &Path, env: EnvId) -> Result<()> {
        let now = Provenance { engine: env.engine(), features: features(), ..Provenance::default() };
        Self::load(dir)?.resumable_on(&now).map_err(|why| {
            Error::Checkpoint(format!("the checkpoint in {} cannot be resumed on this build: {why}", dir.display()))
        })
    }

    /// The fields in which two records differ, named, for a table that keeps their runs apart:
    /// what decides a run's numbers (the processor's model and the device's thread count do not).
    pub fn differences(&self, other: &Provenance) -> Vec<&'static str> {
        let mut out = Vec::new();
        let fields: [(&'static str, bool); 5] = [
            ("program", self.program != other.program),
            ("commit", self.commit != other.commit || self.dirty != other.dirty),
            ("features", self.features != other.features),
            ("engine", self.engine != other.engine),
            ("products", self.products != other.products),
        ];
        for (name, differs) in fields {
            if differs {
                out.push(name);
            }
        }
        out
    }
}

fn list(features: &[String]) -> String {
    if features.is_empty() {
        "none".into()
    } else {
        features.join(", ")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_record_reads_back_and_an_older_run_reads_as_unknown() {
        let dir = tempfile::tempdir().unwrap();
        assert_eq!(Provenance::load(dir.path()).unwrap(), Provenance::default());
        let now = Provenance::now(EnvId::MountainCar, "cpu (2 GEMM threads, avx2 products)");
        assert_eq!((now.engine.as_str(), now.products.as_str()), ("plain Rust", "cpu avx2"));
        assert_eq!(products_of("gpu (NVIDIA H100 80GB HBM3, Vulkan, DiscreteGpu)"), "gpu NVIDIA H100 80GB HBM3");
        assert!(now.program.starts_with("iterdiayn-gpu "));
        assert!(["true", "false", "unknown"].contains(&now.dirty.as_str()));
        now.write(dir.path()).unwrap();
        assert_eq!(Provenance::load(dir.path()).unwrap(), now);
        // A record with fields left out reads them as unknown.
        std::fs::write(dir.path().join(PROVENANCE_FILE), "engine = \"rapier2d 0.36.1\"\n").unwrap();
        let partial = Provenance::load(dir.path()).unwrap();
        assert_eq!((partial.engine.as_str(), partial.commit.as_str()), ("rapier2d 0.36.1", UNKNOWN));
        std::fs::write(dir.path().join(PROVENANCE_FILE), "engine = [").unwrap();
        assert!(Provenance::load(dir.path()).unwrap_err().to_string().contains("not a record this version reads"));
    }

    #[test]
    fn a_resume_on_another_engine_names_both() {
        let box2d = Provenance { engine: "Box2D 2.3".into(), features: vec!["box2d".into()], ..Provenance::default() };
        let rapier = Provenance { engine: "rapier2d 0.36.1".into(), ..Provenance::default() };
        let why = box2d.resumable_on(&rapier).unwrap_err();
        assert!(why.contains("Box2D 2.3") && why.contains("rapier2d 0.36.1") && why.contains("box2d"), "{why}");
        assert!(Provenance::default().resumable_on(&rapier).is_ok());
        assert_eq!(box2d.differences(&rapier), vec!["features", "engine"]);
    }
}
