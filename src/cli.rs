//! The command line: parsing only; the work lives in the library.

use std::ffi::OsString;
use std::path::PathBuf;

use clap::{Args, CommandFactory, FromArgMatches, Parser, Subcommand};

use crate::config::{DeviceChoice, GpuProduct, TrainConfig};
use crate::error::{Error, Result};

/// DIAYN skill discovery on Soft Actor-Critic that learns how many skills an environment supports.
#[derive(Debug, Parser)]
#[command(name = "iterdiayn-gpu", version, args_conflicts_with_subcommands = true)]
pub struct Cli {
    /// What to do (default: train).
    #[command(subcommand)]
    pub command: Option<Command>,
    /// Training settings when no subcommand is given.
    #[command(flatten)]
    pub train: TrainArgs,
}

/// The subcommands.
// Parsed once per process: the size of the train variant costs nothing.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Train skills (the default when no subcommand is given).
    Train(TrainArgs),
    /// Measure environment steps, gradient updates and whole-loop steps per second.
    Bench(BenchArgs),
    /// Run episodes of a fixed policy (or a recorded action sequence) and print their returns.
    Rollout(RolloutArgs),
    /// List the devices (CPU and GPU adapters) this machine offers.
    Devices,
    /// Print the paper's results table (Top-1, Top-3, average of per-skill returns) from runs.
    Table(TableArgs),
}

/// The policies `rollout` can run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum RolloutPolicy {
    /// Uniform random actions within the bounds.
    Random,
    /// All-zero actions.
    Zero,
    /// The environment's classic hand-written controller.
    Heuristic,
}

/// `rollout`'s arguments.
#[derive(Debug, Clone, Args)]
pub struct RolloutArgs {
    /// Environment.
    #[arg(long, default_value = "bipedal-walker")]
    pub env: String,
    /// Policy to run (ignored with --actions).
    #[arg(long, value_enum, default_value_t = RolloutPolicy::Heuristic)]
    pub policy: RolloutPolicy,
    /// Replay this CSV of actions (one row per step, one column per action value, optional
    /// header) instead of a policy; an episode stops at termination or the end of the rows.
    #[arg(long)]
    pub actions: Option<PathBuf>,
    /// Episodes.
    #[arg(long, default_value_t = 1)]
    pub episodes: usize,
    /// Seed of the resets and the random policy.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Episode step limit (default: the environment's own).
    #[arg(long)]
    pub max_episode_steps: Option<usize>,
    /// Scale of the uniform noise on the start state (hopper; default 5e-3).
    #[arg(long)]
    pub reset_noise: Option<f64>,
    /// Write every step as CSV: step,obs_0…,act_0…,reward,terminated,truncated.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// One JSON object per episode instead of text.
    #[arg(long)]
    pub json: bool,
}

/// `table`'s arguments.
#[derive(Debug, Clone, Args)]
pub struct TableArgs {
    /// Run directories (each with config.toml and metrics.csv).
    #[arg(required = true)]
    pub runs: Vec<PathBuf>,
    /// Also write the table as CSV to this file.
    #[arg(long)]
    pub csv: Option<PathBuf>,
    /// First evaluate every skill of each run's final checkpoint with mean actions.
    #[arg(long)]
    pub eval: bool,
    /// Episodes per skill in the evaluation.
    #[arg(long, default_value_t = 5)]
    pub eval_episodes: usize,
    /// Seed of the evaluation episodes.
    #[arg(long, default_value_t = 12345)]
    pub eval_seed: u64,
}

/// `train`'s arguments.
#[derive(Debug, Clone, Args)]
pub struct TrainArgs {
    /// Repeat a run from its config.toml; flags given as well override the file.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Continue the run in this folder from its latest checkpoint, exactly as if it had never
    /// stopped; --episodes may be raised to train further (and --device, --env-threads,
    /// --log-every, --checkpoint-every changed).
    #[arg(long, value_name = "DIR", conflicts_with_all = ["config", "out"])]
    pub resume: Option<PathBuf>,
    /// The run's settings.
    #[command(flatten)]
    pub cfg: TrainConfig,
}

/// `bench`'s arguments.
#[derive(Debug, Clone, Args)]
pub struct BenchArgs {
    /// Environment.
    #[arg(long, default_value = "bipedal-walker")]
    pub env: String,
    /// Environment copies.
    #[arg(long, default_value_t = 64)]
    pub envs: usize,
    /// Threads stepping the copies (0: one per core).
    #[arg(long, default_value_t = 0)]
    pub env_threads: usize,
    /// Batch size of the updates.
    #[arg(long, default_value_t = 256)]
    pub batch: usize,
    /// Hidden width.
    #[arg(long, default_value_t = 300)]
    pub hidden: usize,
    /// One-hot width and discriminator outputs.
    #[arg(long, default_value_t = 15)]
    pub max_skills: usize,
    /// Device.
    #[arg(long, value_enum, default_value_t = DeviceChoice::Auto)]
    pub device: DeviceChoice,
    /// Seconds each measurement runs for (at least).
    #[arg(long, default_value_t = 3.0, allow_negative_numbers = true)]
    pub seconds: f64,
    /// Gradient updates per environment step in the whole-loop measurement.
    #[arg(long, default_value_t = 1.0)]
    pub updates_per_step: f64,
    /// Independent runs trained side by side (the run axis P) by each measured update and by
    /// the whole loop, whose steps per second count every run's copies.
    #[arg(long, default_value_t = 1)]
    pub runs: usize,
    /// Environment steps of real training before anything is timed, so that updates and the loop
    /// are timed on networks, Adam moments and a replay buffer of a run in progress (0: from the
    /// first full batch).
    #[arg(long, default_value_t = 5000)]
    pub warmup_steps: u64,
    /// Also time each kernel of an update on the GPU (device timestamps; needs a GPU device).
    #[arg(long)]
    pub kernels: bool,
    /// Which GPU kernel computes the matrix products.
    #[arg(long, value_enum, default_value_t = GpuProduct::Auto)]
    pub gpu_product: GpuProduct,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    pub json: bool,
}

/// The `--env` help of this build: every environment it has, with its engine.
fn env_help() -> String {
    let names: Vec<String> =
        iterdiayn_envs::built().iter().map(|(name, engine)| format!("{name} ({engine})")).collect();
    let hopper = if cfg!(feature = "mujoco") { "" } else { "; hopper needs a build with --features mujoco" };
    format!("Environment: {}{hopper}", names.join(", "))
}

/// The command line with the help that depends on the build (which environments it has).
pub fn command() -> clap::Command {
    let env = |c: clap::Command| c.mut_arg("env", |a| a.help(env_help()));
    env(Cli::command()).mut_subcommand("train", env).mut_subcommand("bench", env).mut_subcommand("rollout", env)
}

/// Parse `args`. A `--config` file becomes the defaults, so flags given beside it win.
pub fn parse<I, T>(args: I) -> std::result::Result<Result<Cli>, clap::Error>
where
    I: IntoIterator<Item = T>,
    T: Into<OsString> + Clone,
{
    let args: Vec<OsString> = args.into_iter().map(Into::into).collect();
    let cli = Cli::from_arg_matches(&command().try_get_matches_from(&args)?)?;
    let train = match &cli.command {
        Some(Command::Train(t)) => Some(t),
        None => Some(&cli.train),
        Some(_) => None,
    };
    let config = train.and_then(|t| t.config.clone().or_else(|| t.resume.as_ref().map(|d| d.join("config.toml"))));
    let Some(path) = config else { return Ok(Ok(cli)) };
    if let Some(dir) = train.and_then(|t| t.resume.as_ref()).filter(|_| !path.exists()) {
        return Ok(Err(Error::Config(format!("{} is not a run folder: it has no config.toml", dir.display()))));
    }
    let saved = match TrainConfig::load(&path) {
        Ok(c) => c,
        Err(e) => return Ok(Err(e)),
    };
    let table = match toml::Value::try_from(&saved) {
        Ok(toml::Value::Table(t)) => t,
        _ => return Ok(Err(Error::Config(format!("config file {} is not a table of settings", path.display())))),
    };
    let with_defaults = |mut cmd: clap::Command| {
        for (key, value) in &table {
            let text = match value {
                toml::Value::String(s) => s.clone(),
                other => other.to_string(),
            };
            // clap keeps defaults for the life of the process.
            let text: &'static str = Box::leak(text.into_boxed_str());
            cmd = cmd.mut_arg(key.as_str(), |a| a.default_value(text));
        }
        cmd
    };
    let cmd = with_defaults(command()).mut_subcommand("train", with_defaults);
    let matches = cmd.try_get_matches_from(&args)?;
    Ok(Ok(Cli::from_arg_matches(&matches)?))
}
