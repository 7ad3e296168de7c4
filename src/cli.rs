//! The command line: parsing only; the work lives in the library.

use std::ffi::OsString;
use std::path::PathBuf;

use clap::{Args, CommandFactory, FromArgMatches, Parser, Subcommand};

use crate::config::{Critics, DeviceChoice, GpuProduct, Learner, ProductKernel, TrainConfig};
use crate::error::{Error, Result};
use crate::run::names;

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
    /// Train a grid of methods × swept settings × seeds, side by side on one device, or write it
    /// as a Slurm job array.
    Grid(GridArgs),
    /// Draw the paper's figures (skills, best return, pseudo-reward, Diverse metrics) from runs.
    Plot(PlotArgs),
    /// Play skills of a run's checkpoint with mean actions and write a GIF of each.
    Render(RenderArgs),
    /// Write one self-contained page: the results table, the figures, every skill's video and
    /// each run's settings.
    Report(ReportArgs),
    /// Train one skill of a run further on the environment's own reward (or, with
    /// --from-scratch, the same agent from fresh weights, to compare).
    Finetune(FinetuneArgs),
}

/// The flags of a fine-tune's skill and start, shared by `finetune` and `grid --finetune`.
#[derive(Debug, Clone, Args)]
pub struct TuneArgs {
    /// The skill (a number), or `best`: the active skill whose mean actions score the best mean
    /// return over --select-episodes episodes.
    #[arg(long, value_name = "K|best")]
    pub skill: Option<SkillChoice>,
    /// Episodes each active skill plays for --skill best.
    #[arg(long, default_value_t = 5)]
    pub select_episodes: usize,
    /// Where the critics start: fresh weights, or the source run's (which valued the
    /// pseudo-reward).
    #[arg(long, value_enum, default_value_t = Critics::Fresh)]
    pub critics: Critics,
    /// Fresh weights everywhere and the rest the same (seeds, skill input, budget): the
    /// comparison every fine-tune needs.
    #[arg(long)]
    pub from_scratch: bool,
    /// Gradient updates in which only the critics learn, the actor and α held as they start (so
    /// fresh critics learn the task's values before they move the skill).
    #[arg(long, default_value_t = 0)]
    pub actor_delay: u64,
}

impl TuneArgs {
    /// What these flags choose; `alpha_given` when --alpha was given.
    pub fn choice(&self, alpha_given: bool) -> Result<crate::finetune::Choice> {
        let skill = match self.skill {
            None => return Err(Error::Config("a fine-tune needs --skill K or --skill best".into())),
            Some(SkillChoice::Best) => None,
            Some(SkillChoice::Skill(k)) => Some(k),
        };
        crate::config::check_finetune_start(self.critics, self.from_scratch)?;
        Ok(crate::finetune::Choice {
            skill,
            select_episodes: self.select_episodes,
            critics: self.critics,
            from_scratch: self.from_scratch,
            alpha_given,
            actor_delay: self.actor_delay,
        })
    }
}

impl FinetuneArgs {
    /// What the flags choose.
    pub fn choice(&self) -> Result<crate::finetune::Choice> {
        self.tune.choice(self.given.iter().any(|g| g == "alpha"))
    }
}

/// Which skill a fine-tune trains.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SkillChoice {
    /// This skill.
    Skill(usize),
    /// The active skill with the best mean return over the selection episodes.
    Best,
}

impl std::str::FromStr for SkillChoice {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s {
            "best" => Ok(Self::Best),
            k => k.parse().map(Self::Skill).map_err(|_| format!("'{k}' is neither a skill number nor 'best'")),
        }
    }
}

/// `finetune`'s arguments. The source run's config.toml gives the defaults of the training
/// settings, so flags given change only what they name.
#[derive(Debug, Clone, Args)]
pub struct FinetuneArgs {
    /// The skill discovery run whose skill is trained further (its folder).
    #[arg(value_name = "RUN")]
    pub run: PathBuf,
    /// Which skill, and how it starts.
    #[command(flatten)]
    pub tune: TuneArgs,
    /// The training settings given on the command line, as config.toml names them (log α
    /// comes from the source run unless `alpha` is among them).
    #[arg(skip)]
    pub given: Vec<String>,
    /// The run's settings (their defaults the source run's).
    #[command(flatten)]
    pub cfg: TrainConfig,
}

/// `report`'s arguments.
#[derive(Debug, Clone, Args)]
pub struct ReportArgs {
    /// Run directories or grid folders.
    #[arg(required = true)]
    pub runs: Vec<PathBuf>,
    /// Folder for the page (index.html, figures/, videos/).
    #[arg(long)]
    pub out: PathBuf,
    /// Rounds of the figures' trailing mean (as `plot --smooth`).
    #[arg(long, default_value_t = 10)]
    pub smooth: usize,
    /// Leave out the videos of skills (they take a while for many runs).
    #[arg(long)]
    pub no_videos: bool,
    /// Seed of the videos' episodes.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Step limit of the videos' episodes (default: each run's own).
    #[arg(long)]
    pub max_episode_steps: Option<usize>,
}

/// `render`'s arguments.
#[derive(Debug, Clone, Args)]
pub struct RenderArgs {
    /// The run directory (its latest checkpoint is played).
    pub run: PathBuf,
    /// The skill to play.
    #[arg(long, conflicts_with = "all_skills")]
    pub skill: Option<usize>,
    /// Play every skill the run ended with, and write a contact sheet of them all.
    #[arg(long)]
    pub all_skills: bool,
    /// Folder for the videos (skill-K.gif, contact-sheet.png).
    #[arg(long)]
    pub out: PathBuf,
    /// Seed of the episodes' start.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Episode step limit (default: the run's own).
    #[arg(long)]
    pub max_episode_steps: Option<usize>,
}

/// `plot`'s arguments.
#[derive(Debug, Clone, Args)]
pub struct PlotArgs {
    /// Run directories or grid folders.
    #[arg(required = true)]
    pub runs: Vec<PathBuf>,
    /// Folder for the figures (PNG, SVG, and the numbers behind each as CSV).
    #[arg(long)]
    pub out: PathBuf,
    /// Rounds of the trailing mean that smooths the pseudo-reward and the Diverse metrics of
    /// each run before runs are averaged (1: none).
    #[arg(long, default_value_t = 10)]
    pub smooth: usize,
}

/// `grid`'s arguments.
#[derive(Debug, Clone, Args)]
pub struct GridArgs {
    /// A grid folder (with its grid.toml) to go on with: trains what is not yet trained, or with
    /// --task only that array task's runs. Give no other settings with it.
    #[arg(value_name = "GRID")]
    pub folder: Option<PathBuf>,
    /// A plan file (TOML) listing the grid's runs, each with every setting in which it differs
    /// from the plan's [settings] and the defaults (paper/hopper.toml, paper/bipedal-walker.toml),
    /// instead of --methods, --seeds and --sweep.
    #[arg(long, value_name = "FILE", conflicts_with_all = ["methods", "seeds", "sweep"])]
    pub plan: Option<PathBuf>,
    /// The methods, comma separated.
    #[arg(long, value_enum, value_delimiter = ',', default_value = "baseline,naive,envinformed,diverse1,diverse2")]
    pub methods: Vec<crate::config::Method>,
    /// The seeds, comma separated.
    #[arg(long, value_delimiter = ',', default_value = "0")]
    pub seeds: Vec<u64>,
    /// A setting each run may have of its own and its values, as SETTING=V1,V2 (for example
    /// threshold=0.5,0.7); give it again for another setting. Settings that shape the networks,
    /// the environment or the updates are one for the whole grid.
    #[arg(long, value_name = "SETTING=VALUES")]
    pub sweep: Vec<String>,
    /// Runs trained side by side in one pass (default: every run on a GPU, one at a time on the
    /// CPU, where that is fastest per run).
    #[arg(long)]
    pub runs_per_pass: Option<usize>,
    /// Train only array task K's runs of the grid in GRID (what a Slurm array task runs).
    #[arg(long, value_name = "K", requires = "folder")]
    pub task: Option<usize>,
    /// Write the grid's Slurm job array (grid.sbatch in the grid folder) and print the sbatch
    /// command, instead of training.
    #[arg(long)]
    pub slurm: bool,
    /// Runs per array task.
    #[arg(long, default_value_t = 1)]
    pub runs_per_task: usize,
    /// Slurm partition of the array's tasks.
    #[arg(long, requires = "slurm")]
    pub partition: Option<String>,
    /// Slurm time limit of each task (for example 02:00:00).
    #[arg(long, requires = "slurm")]
    pub time: Option<String>,
    /// GPUs per array task.
    #[arg(long, requires = "slurm")]
    pub gpus_per_task: Option<usize>,
    /// CPUs per array task.
    #[arg(long, requires = "slurm")]
    pub cpus_per_task: Option<usize>,
    /// Fine-tune every run of this grid folder instead (each run's settings its source's under
    /// the flags given), with --skill and the fine-tune's flags; --seeds gives each source's
    /// fine-tunes their seeds (default: the source's own).
    #[arg(long, value_name = "GRID", conflicts_with_all = ["plan", "methods", "sweep", "folder"])]
    pub finetune: Option<PathBuf>,
    /// A fine-tune's skill and start (with --finetune).
    #[command(flatten)]
    pub tune: TuneArgs,
    /// The settings every run starts from (--out is the grid folder).
    #[command(flatten)]
    pub cfg: TrainConfig,
    /// The settings of `cfg` given on the command line, as config.toml names them (a plan may
    /// not set them again).
    #[arg(skip)]
    pub given: Vec<String>,
}

/// A grid's flags that its plan replaces or that a grid folder already holds: one sentence
/// for each misuse, before anything runs.
fn check_grid_flags(matches: &clap::ArgMatches) -> Result<()> {
    let given = |id: &str| matches.value_source(id) == Some(clap::parser::ValueSource::CommandLine);
    for (id, instead) in [("method", "--methods"), ("seed", "--seeds"), ("runs", "--runs-per-pass")] {
        if given(id) {
            return Err(Error::Config(format!(
                "grid takes {instead}, not --{id} (each run of a grid has its own, from the grid's lists)"
            )));
        }
    }
    if matches.get_one::<PathBuf>("finetune").is_some() {
        check_finetune_flags(
            &matches.ids().filter(|id| given(id.as_str())).map(|id| id.to_string()).collect::<Vec<_>>(),
        )?;
    } else {
        let tune = ["skill", "select_episodes", "critics", "from_scratch", "actor_delay"];
        if let Some(id) = tune.into_iter().find(|id| given(id)) {
            return Err(Error::Config(format!(
                "--{} belongs to a fine-tune: give it with --finetune GRID",
                id.replace('_', "-")
            )));
        }
    }
    if matches.get_one::<PathBuf>("folder").is_none() {
        return Ok(());
    }
    let kept = [
        "folder",
        "task",
        "runs_per_pass",
        "slurm",
        "runs_per_task",
        "partition",
        "time",
        "gpus_per_task",
        "cpus_per_task",
    ];
    let ids: Vec<String> = matches.ids().map(|id| id.to_string()).collect();
    if let Some(id) = ids.iter().find(|id| !kept.contains(&id.as_str()) && given(id)) {
        return Err(Error::Config(format!(
            "--{} cannot be given with a grid folder, whose grid.toml holds every run's settings; make a new grid with --out instead",
            id.replace('_', "-")
        )));
    }
    Ok(())
}

/// Refuses the settings a fine-tune sets itself, among those `given` (as config.toml names
/// them): it trains one skill of its source with the source's skills and no schedule, so the
/// method, the skill counts and the schedule's rules would be silently overruled.
fn check_finetune_flags(given: &[String]) -> Result<()> {
    let set_by_the_finetune = crate::config::roles::schedule_settings();
    let set = |g: &str| g == "method" || set_by_the_finetune.contains(&g);
    match given.iter().find(|g| set(g.as_str())) {
        Some(id) => Err(Error::Config(format!(
            "--{} has no say in a fine-tune, which trains one skill of its source run with that run's skills and no \
             schedule; leave it out",
            id.replace('_', "-")
        ))),
        None => Ok(()),
    }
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
    /// Environment (default: bipedal-walker; with --checkpoint, the run's own, and no other).
    #[arg(long)]
    pub env: Option<String>,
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
    /// Seed of the resets and the random policy: episode e starts from seed S + e (on the Box2D
    /// walker, Gymnasium's `reset(seed=S+e)`).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Episode step limit (default: the environment's own).
    #[arg(long)]
    pub max_episode_steps: Option<usize>,
    /// The environment's options, as `train`'s flags.
    #[command(flatten)]
    pub flags: crate::config::EnvFlags,
    /// Write every step as CSV, one row per step as Gymnasium's step pairs them (Minari's
    /// convention): episode,step,obs_0…,act_0…,reward,next_obs_0…,terminated,truncated, where
    /// obs is the observation the action was taken in (the first row of an episode holds its
    /// reset observation) and next_obs the one the step returned.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// One JSON object per episode instead of text.
    #[arg(long)]
    pub json: bool,
    /// Write a GIF of each episode into this folder (episode-E.gif).
    #[arg(long, value_name = "DIR")]
    pub render: Option<PathBuf>,
    /// Play a trained skill of this run's latest checkpoint (on the run's environment) instead
    /// of a fixed policy.
    #[arg(long, value_name = "RUN", requires = "skill", conflicts_with = "actions")]
    pub checkpoint: Option<PathBuf>,
    /// The skill to play with --checkpoint.
    #[arg(long, requires = "checkpoint")]
    pub skill: Option<usize>,
    /// With --checkpoint, sample actions as training does instead of the skill's mean action.
    #[arg(long, requires = "checkpoint")]
    pub sampled: bool,
}

/// `table`'s arguments.
#[derive(Debug, Clone, Args)]
pub struct TableArgs {
    /// Run directories (each with config.toml and metrics.csv), or grid folders (each of their runs).
    #[arg(required = true)]
    pub runs: Vec<PathBuf>,
    /// Also write the table as CSV to this file.
    #[arg(long)]
    pub csv: Option<PathBuf>,
    /// First evaluate every active skill of each run's final checkpoint.
    #[arg(long)]
    pub eval: bool,
    /// Episodes per skill in the evaluation.
    #[arg(long, default_value_t = 5)]
    pub eval_episodes: usize,
    /// How the evaluated skills act: their mean actions, or actions sampled as in training
    /// (with --eval-episodes 1, the published code's evaluation).
    #[arg(long, value_enum, default_value_t = crate::results::eval::Policy::Mean, requires = "eval")]
    pub eval_actions: crate::results::eval::Policy,
    /// Seed of the evaluation episodes.
    #[arg(long, default_value_t = 12345)]
    pub eval_seed: u64,
    /// With --eval, also print each skill's mean evaluation return, a row per run.
    #[arg(long, requires = "eval")]
    pub per_skill: bool,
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
    #[arg(long, default_value = crate::config::DEFAULT_ENV)]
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
    #[arg(long, default_value_t = 3.0)]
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
    /// Which CPU kernel computes the matrix products (default: the widest this processor runs).
    #[arg(long, value_enum)]
    pub cpu_product: Option<ProductKernel>,
    /// The learner whose updates are timed (sac-v1: the reference rules' state-value learner).
    #[arg(long, value_enum, default_value_t = Learner::SacV2)]
    pub learner: Learner,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    pub json: bool,
}

/// The `--env` help of this build: every environment it has, with its engine.
fn env_help() -> String {
    let names: Vec<String> = iterdiayn_envs::EnvId::ALL
        .into_iter()
        .filter(|e| e.built())
        .map(|e| format!("{e} ({}, {})", e.published_id(), e.engine_name()))
        .collect();
    let hopper = if cfg!(feature = "mujoco") {
        ""
    } else {
        "; hopper and the MuJoCo suite (half-cheetah, ant, walker2d, swimmer, humanoid) need a build with --features mujoco"
    };
    let box2d =
        if cfg!(feature = "box2d") { "" } else { "; the walkers on Box2D, Gymnasium's engine, need --features box2d" };
    format!("Environment: {}{hopper}{box2d}", names.join(", "))
}

/// The command line with the help that depends on the build (which environments it has).
pub fn command() -> clap::Command {
    let env = |c: clap::Command| c.mut_arg("env", |a| a.help(env_help()));
    numbers_as_values(
        env(Cli::command())
            .mut_subcommand("train", env)
            .mut_subcommand("bench", env)
            .mut_subcommand("rollout", env)
            .mut_subcommand("grid", env)
            .mut_subcommand("finetune", env),
    )
}

/// Every flag that takes a value takes one that looks like a negative number, so that `--envs -1`
/// is refused for its value, in the same words as `--envs 1.5`, rather than as an unknown flag.
fn numbers_as_values(c: clap::Command) -> clap::Command {
    c.mut_args(|a| if a.get_action().takes_values() { a.allow_negative_numbers(true) } else { a })
        .mut_subcommands(numbers_as_values)
}

/// Why the command line was not taken.
#[derive(Debug)]
pub enum Refused {
    /// clap's own verdict: help or version asked for, or flags it could not parse (it prints
    /// and exits with its own status).
    Flags(clap::Error),
    /// Flags that parse but say something impossible, or a config file that cannot be read.
    Input(Error),
}

impl From<clap::Error> for Refused {
    fn from(e: clap::Error) -> Self {
        Self::Flags(in_words(e))
    }
}

/// clap's refusal of a value that is not a number of the flag's kind says it as the standard
/// library's parser does ("invalid digit found in string", "invalid float literal"); this says
/// what the flag takes instead, in the words the config files' refusals use. A value that is not
/// one of a flag's names (`--method smart`) is said in one sentence too, the names listed, where
/// clap spread it over a block of lines, and so is a refusal by one of the project's own parsers
/// (`--env`'s, `--skill`'s), in that parser's words. Other refusals are clap's own.
fn in_words(e: clap::Error) -> clap::Error {
    use clap::error::{ContextKind, ContextValue, ErrorKind};
    use std::num::{ParseFloatError, ParseIntError};
    let context = |kind| match e.get(kind) {
        Some(ContextValue::String(s)) => Some(s.clone()),
        _ => None,
    };
    let (Some(flag), Some(value)) = (context(ContextKind::InvalidArg), context(ContextKind::InvalidValue)) else {
        return e;
    };
    let flag = flag.split_whitespace().next().unwrap_or_default();
    let sentence = match (std::error::Error::source(&e), e.get(ContextKind::ValidValue)) {
        (Some(s), _) if s.is::<ParseIntError>() => crate::error::wrong_kind(flag, &value, crate::error::WHOLE_NUMBER),
        (Some(s), _) if s.is::<ParseFloatError>() => crate::error::wrong_kind(flag, &value, crate::error::NUMBER),
        (_, Some(ContextValue::Strings(names))) if e.kind() == ErrorKind::InvalidValue => {
            let like =
                context(ContextKind::SuggestedValue).map(|v| format!(" (did you mean '{v}'?)")).unwrap_or_default();
            format!("{flag} takes one of {}, not '{value}'{like}", names.join(", "))
        }
        // A parser of the project's own (an environment's name, a skill) said what is wrong.
        (Some(reason), _) if e.kind() == ErrorKind::ValueValidation => format!("{flag}: {reason}"),
        _ => return e,
    };
    clap::Error::raw(ErrorKind::ValueValidation, sentence + "\n").with_cmd(&command())
}

/// Parse `args`. A `--config` file becomes the defaults, so flags given beside it win.
pub fn parse<I, T>(args: I) -> std::result::Result<Cli, Refused>
where
    I: IntoIterator<Item = T>,
    T: Into<OsString> + Clone,
{
    let args: Vec<OsString> = args.into_iter().map(Into::into).collect();
    let matches = command().try_get_matches_from(&args)?;
    let mut cli = Cli::from_arg_matches(&matches)?;
    if let Some(grid) = matches.subcommand_matches("grid") {
        if let Err(e) = check_grid_flags(grid) {
            return Err(Refused::Input(e));
        }
        if let Some(Command::Grid(g)) = &mut cli.command {
            let given = |id: &&clap::Id| grid.value_source(id.as_str()) == Some(clap::parser::ValueSource::CommandLine);
            g.given = grid.ids().filter(given).map(|id| id.to_string()).collect();
        }
    }
    let train = match &cli.command {
        Some(Command::Train(t)) => Some(t),
        None => Some(&cli.train),
        Some(_) => None,
    };
    let config = train.and_then(|t| t.config.clone().or_else(|| t.resume.as_ref().map(|d| d.join(names::CONFIG))));
    let source = match &cli.command {
        Some(Command::Finetune(f)) => Some(&f.run),
        _ => None,
    };
    let Some(path) = config.or_else(|| source.map(|run| run.join(names::CONFIG))) else { return Ok(cli) };
    let folder = train.and_then(|t| t.resume.as_ref()).or(source);
    if let Some(dir) = folder.filter(|_| !path.exists()) {
        return Err(Refused::Input(crate::run::not_a_run_folder(dir)));
    }
    let saved = match TrainConfig::load(&path) {
        Ok(c) => c,
        Err(e) => return Err(Refused::Input(e)),
    };
    let table = saved.to_table();
    let with_defaults = |mut cmd: clap::Command| {
        // A setting without a flag (a fine-tune's source) is carried over below.
        let flags: Vec<String> = cmd.get_arguments().map(|a| a.get_id().to_string()).collect();
        for (key, value) in table.iter().filter(|(key, _)| flags.contains(key)) {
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
    let cmd = with_defaults(command()).mut_subcommand("train", with_defaults).mut_subcommand("finetune", with_defaults);
    let matches = cmd.try_get_matches_from(&args)?;
    let mut cli = Cli::from_arg_matches(&matches)?;
    match &mut cli.command {
        Some(Command::Train(t)) => t.cfg.finetune = saved.finetune,
        None => cli.train.cfg.finetune = saved.finetune,
        Some(Command::Finetune(f)) => {
            let m = matches.subcommand_matches("finetune").expect("the finetune subcommand");
            let given = |id: &&clap::Id| m.value_source(id.as_str()) == Some(clap::parser::ValueSource::CommandLine);
            f.given = m.ids().filter(given).map(|id| id.to_string()).collect();
            check_finetune_flags(&f.given).map_err(Refused::Input)?;
        }
        Some(_) => {}
    }
    Ok(cli)
}
