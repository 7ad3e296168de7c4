//! A grid of runs: methods × swept settings × seeds on one environment, planned from the
//! command line, written down in `grid.toml`, trained in passes that share the run axis, and
//! sliced into tasks for a Slurm job array.
//!
//! The plan is the one place a grid's runs are made: the local command, a Slurm array task and a
//! restarted grid all read the same `grid.toml`, so they agree on every run's settings and
//! folder.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::config::{roles, Method, TrainConfig};
use crate::error::{Error, Result};
use crate::run::names;

mod plan_file;

/// The file in a grid folder that names its runs.
pub const GRID_FILE: &str = "grid.toml";

/// The version of `grid.toml`'s layout.
const FORMAT: u32 = 1;

/// One swept setting and its values, as given (`--sweep threshold=0.5,0.7`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Sweep {
    /// The setting, as config.toml names it (`min_rounds`).
    pub setting: String,
    /// Its values, as written on the command line.
    pub values: Vec<String>,
}

/// One run of a grid.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GridRun {
    /// Its folder inside the grid folder.
    pub dir: String,
    /// Its method.
    pub method: Method,
    /// Its seed.
    pub seed: u64,
    /// The value of each swept setting, as given.
    #[serde(default)]
    pub swept: BTreeMap<String, String>,
    /// Every setting of the run, as its own config.toml holds them.
    pub config: TrainConfig,
}

/// `grid.toml`: how the grid was asked for and every run it holds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Grid {
    /// The layout's version.
    pub format: u32,
    /// The methods, in the order given.
    pub methods: Vec<Method>,
    /// The seeds, in the order given.
    pub seeds: Vec<u64>,
    /// The swept settings, in the order given.
    #[serde(default)]
    pub sweeps: Vec<Sweep>,
    /// Runs per Slurm array task (`--runs-per-task`): task t trains runs `t·K .. (t+1)·K`.
    pub runs_per_task: usize,
    /// The plan file the runs were read from (`--plan`), when they were.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub plan: Option<String>,
    /// The grid folder whose runs these fine-tune (`--finetune`), when they do.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub finetune_of: Option<String>,
    /// What planning says about the runs (a swept setting a method ignores), for the user.
    #[serde(skip)]
    pub notes: Vec<String>,
    /// Every run, methods outermost, then each sweep in order, seeds innermost.
    pub runs: Vec<GridRun>,
}

/// What a grid asks for, before it is planned.
#[derive(Debug, Clone)]
pub struct GridRequest<'a> {
    /// The settings every run starts from (the train flags given).
    pub base: &'a TrainConfig,
    /// `--methods`.
    pub methods: &'a [Method],
    /// `--seeds`.
    pub seeds: &'a [u64],
    /// `--sweep`, each `setting=v1,v2,…`.
    pub sweeps: &'a [String],
    /// `--runs-per-task`.
    pub runs_per_task: usize,
}

/// Where a run of a grid stands, from its folder.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RunStatus {
    /// Nothing trained yet.
    Fresh,
    /// Started and stopped; its checkpoint holds this many rounds.
    Stopped(usize),
    /// Trained all its rounds.
    Finished,
}

/// `setting` written as a flag.
fn flag(setting: &str) -> String {
    format!("--{}", setting.replace('_', "-"))
}

/// One value of a swept setting as TOML would hold it: an integer, a number, or text.
fn toml_value(text: &str) -> toml::Value {
    if let Ok(i) = text.parse::<i64>() {
        toml::Value::Integer(i)
    } else if let Ok(x) = text.parse::<f64>() {
        toml::Value::Float(x)
    } else {
        toml::Value::String(text.to_string())
    }
}

/// Parse one `--sweep` argument, checking that the setting is one a run may have of its own.
fn parse_sweep(arg: &str) -> Result<Sweep> {
    let bad = |why: String| Err(Error::Config(format!("--sweep {arg}: {why}")));
    let example = "as in --sweep threshold=0.5,0.7";
    let Some((name, values)) = arg.split_once('=') else {
        return bad(format!("give a setting and its values, {example}"));
    };
    let setting = name.trim().trim_start_matches("--").replace('-', "_");
    if setting.is_empty() {
        return bad(format!("give the setting's name before '=', {example}"));
    }
    let sweepable: Vec<&str> = roles::per_run().into_iter().filter(|s| !["method", "seed"].contains(s)).collect();
    if setting == "method" || setting == "seed" {
        return bad(format!("{} has its own list, {}s", flag(&setting), flag(&setting)));
    }
    if !sweepable.contains(&setting.as_str()) {
        let known = roles::SETTINGS.iter().any(|s| s.name == setting) || setting == "out";
        let list = sweepable.iter().map(|s| flag(s)).collect::<Vec<_>>().join(", ");
        return match known {
            true => bad(format!(
                "{} shapes the networks, the environment, the updates or the session, which every run of a grid shares; give it once as {} (a grid may sweep {list})",
                flag(&setting),
                flag(&setting)
            )),
            false => bad(format!("there is no setting {}; a grid may sweep {list}", flag(&setting))),
        };
    }
    let values: Vec<String> = values.split(',').map(|v| v.trim().to_string()).collect();
    if values.iter().any(String::is_empty) {
        return bad("a value is empty".into());
    }
    if let Some(v) = values.iter().find(|v| !is_name_text(v)) {
        return bad(format!("the value {v:?} cannot be part of a folder name (letters, digits and . _ - + only)"));
    }
    if let Some(v) = values.iter().enumerate().find_map(|(i, v)| values[..i].contains(v).then_some(v)) {
        return bad(format!("{v} is given twice"));
    }
    Ok(Sweep { setting, values })
}

impl Grid {
    /// The grid `req` asks for: every combination, each run's settings checked.
    pub fn plan(req: &GridRequest) -> Result<Self> {
        let list_error = |what: &str| Err(Error::Config(format!("{what} is empty; give at least one")));
        if req.methods.is_empty() {
            return list_error("--methods");
        }
        if req.seeds.is_empty() {
            return list_error("--seeds");
        }
        crate::bounds::check("--runs-per-task", req.runs_per_task as u64)?;
        if let Some(m) = req.methods.iter().enumerate().find_map(|(i, m)| req.methods[..i].contains(m).then_some(m)) {
            return Err(Error::Config(format!("--methods names {} twice", m.name())));
        }
        if let Some(s) = req.seeds.iter().enumerate().find_map(|(i, s)| req.seeds[..i].contains(s).then_some(s)) {
            return Err(Error::Config(format!("--seeds names {s} twice")));
        }
        for &s in req.seeds {
            crate::bounds::check_seed("--seeds", s)?;
        }
        let sweeps: Vec<Sweep> = req.sweeps.iter().map(|s| parse_sweep(s)).collect::<Result<_>>()?;
        if let Some(s) =
            sweeps.iter().enumerate().find_map(|(i, s)| sweeps[..i].iter().any(|t| t.setting == s.setting).then_some(s))
        {
            return Err(Error::Config(format!("--sweep names {} twice", flag(&s.setting))));
        }
        // Every combination of the swept values, the first sweep outermost.
        let mut combos: Vec<Vec<(String, String)>> = vec![Vec::new()];
        for sweep in &sweeps {
            combos = combos
                .iter()
                .flat_map(|c| {
                    sweep.values.iter().map(move |v| [c.clone(), vec![(sweep.setting.clone(), v.clone())]].concat())
                })
                .collect();
        }
        let base = TrainConfig { runs: 1, out: None, ..req.base.clone() };
        let (mut runs, mut notes) = (Vec::new(), Vec::new());
        for &method in req.methods {
            // A swept setting the method never reads would give the same run once per value: the
            // method's runs sweep only what it reads.
            let ignored = crate::config::ignored_by(method);
            let name = method.name();
            for sweep in sweeps.iter().filter(|s| ignored.contains(&s.setting.as_str())) {
                notes.push(format!(
                    "{name} ignores {}: its runs are trained once, not once per value",
                    flag(&sweep.setting)
                ));
            }
            let mut own: Vec<Vec<(String, String)>> = Vec::new();
            for combo in &combos {
                let read: Vec<(String, String)> =
                    combo.iter().filter(|(s, _)| !ignored.contains(&s.as_str())).cloned().collect();
                if read.len() < combo.len() {
                    // A value the method ignores is still a value given: checked as a run would
                    // take it, so that a bad one is refused rather than passed over.
                    let unread: Vec<String> =
                        combo.iter().filter(|c| !read.contains(c)).map(|(s, v)| swept_as_given(s, v)).collect();
                    Self::run(&base, method, req.seeds[0], combo)?.config.validate().map_err(|e| {
                        Error::Config(format!("--sweep {} (which {name} ignores): {e}", unread.join(" ")))
                    })?;
                }
                if !own.contains(&read) {
                    own.push(read);
                }
            }
            for combo in &own {
                for &seed in req.seeds {
                    runs.push(Self::run(&base, method, seed, combo)?);
                }
            }
        }
        for run in &runs {
            run.config.validate().map_err(|e| Error::Config(format!("run {}: {e}", run.dir)))?;
        }
        let grid = Self {
            format: FORMAT,
            methods: req.methods.to_vec(),
            seeds: req.seeds.to_vec(),
            sweeps,
            runs_per_task: req.runs_per_task,
            plan: None,
            finetune_of: None,
            notes,
            runs,
        };
        Ok(grid)
    }

    /// One run of the grid: `base` with its method, seed and swept values.
    fn run(base: &TrainConfig, method: Method, seed: u64, combo: &[(String, String)]) -> Result<GridRun> {
        let mut t = TrainConfig { method, seed, ..base.clone() }.to_table();
        for (setting, value) in combo {
            t.insert(setting.clone(), toml_value(value));
        }
        let config: TrainConfig = toml::Value::Table(t).try_into().map_err(|e: toml::de::Error| {
            let (setting, value) = combo.iter().find(|(s, v)| !fits(s, v)).cloned().unwrap_or_default();
            let why = not_a_number(&setting, &value).unwrap_or_else(|| crate::error::toml_reason(&e));
            Error::Config(format!("--sweep {}: {why}", swept_as_given(&setting, &value)))
        })?;
        let name = method.name();
        let swept: String = combo.iter().map(|(s, v)| format!("__{}-{v}", s.replace('_', "-"))).collect();
        let dir = format!("{name}{swept}__seed-{seed}");
        Ok(GridRun { dir, method, seed, swept: combo.iter().cloned().collect(), config })
    }

    /// A fine-tune of every run of the grid (or run) folder `source` as `choice` says: each
    /// run's settings its source's, the settings named in `given` taken from `base` (the flags
    /// given), one fine-tune per seed of `seeds` (else the source's own seed). A run's folder is
    /// its source's name with `__finetune` (or `__scratch`) and, with `seeds`, `__seed-<seed>`.
    pub fn finetunes(
        source: &Path,
        base: &TrainConfig,
        given: &[String],
        choice: &crate::finetune::Choice,
        seeds: Option<&[u64]>,
        runs_per_task: usize,
    ) -> Result<Self> {
        crate::bounds::check("--runs-per-task", runs_per_task as u64)?;
        let be = crate::backend::CpuBackend::<f32>::new();
        let flags = base.to_table();
        let over = |src: &TrainConfig| -> Result<TrainConfig> {
            let mut t = TrainConfig { runs: 1, out: None, ..src.clone() }.to_table();
            for key in given.iter().filter(|k| !["seed", "runs", "out"].contains(&k.as_str())) {
                if let Some(v) = flags.get(key) {
                    t.insert(key.clone(), v.clone());
                }
            }
            toml::Value::Table(t).try_into().map_err(|e: toml::de::Error| Error::Config(crate::error::toml_reason(&e)))
        };
        let mode = if choice.from_scratch { "scratch" } else { "finetune" };
        let (mut runs, mut all_seeds) = (Vec::new(), Vec::new());
        for dir in run_folders(source)? {
            let src = TrainConfig::load(&dir.join(names::CONFIG))?;
            let name = dir.file_name().and_then(|n| n.to_str()).unwrap_or("run").to_string();
            for seed in seeds.map_or_else(|| vec![src.seed], <[u64]>::to_vec) {
                let cfg = TrainConfig { seed, ..over(&src)? };
                let config = crate::finetune::plan(&be, &dir, &cfg, choice)?;
                config.validate()?;
                let folder = match seeds {
                    Some(_) => format!("{name}__{mode}__seed-{seed}"),
                    None => format!("{name}__{mode}"),
                };
                if !is_folder_name(&folder) {
                    return Err(Error::Config(format!("{} cannot name a run folder of a grid", folder)));
                }
                if !all_seeds.contains(&seed) {
                    all_seeds.push(seed);
                }
                runs.push(GridRun { dir: folder, method: Method::Baseline, seed, swept: BTreeMap::new(), config });
            }
        }
        Ok(Self {
            format: FORMAT,
            methods: vec![Method::Baseline],
            seeds: all_seeds,
            sweeps: Vec::new(),
            runs_per_task,
            plan: None,
            finetune_of: Some(source.display().to_string()),
            notes: Vec::new(),
            runs,
        })
    }

    /// Read the grid in `folder`.
    pub fn load(folder: &Path) -> Result<Self> {
        let path = folder.join(GRID_FILE);
        if !path.exists() {
            return Err(Error::Config(format!(
                "{} is not a grid folder: it has no {GRID_FILE} (`iterdiayn-gpu grid --out {}` makes one)",
                folder.display(),
                folder.display()
            )));
        }
        let text = crate::files::read_text(&path).map_err(Error::io("read", &path))?;
        let grid: Self = toml::from_str(&text).map_err(|e| {
            Error::Config(format!(
                "{} is not a grid file this version reads: {}",
                path.display(),
                crate::error::toml_reason(&e)
            ))
        })?;
        if grid.format != FORMAT || grid.runs.is_empty() || grid.runs_per_task == 0 {
            return Err(Error::Config(format!(
                "{} is not a grid file this version reads (format {}, {} runs)",
                path.display(),
                grid.format,
                grid.runs.len()
            )));
        }
        // A run's folder is a name inside the grid folder: nothing a task writes leaves the grid.
        if let Some(run) = grid.runs.iter().find(|r| !is_folder_name(&r.dir)) {
            return Err(Error::Config(format!(
                "{} names the run folder {:?}, which is not a plain name inside the grid folder (letters, digits and . _ - + only, not . or ..)",
                path.display(),
                run.dir
            )));
        }
        Ok(grid)
    }

    /// Write `grid.toml` into `folder`, or check that the one there holds this grid's runs:
    /// the grid in force is returned. Its split into array tasks stays as the file has it (an
    /// array may be running on it) unless `retask`, when a new job array is being written.
    pub fn write_or_match(mut self, folder: &Path, retask: bool) -> Result<Self> {
        let path = folder.join(GRID_FILE);
        if path.exists() {
            let held = Self::load(folder)?;
            if held.runs != self.runs {
                return Err(Error::Config(format!(
                    "{} holds another grid (its {GRID_FILE} has other runs or settings); pass another --out, or `iterdiayn-gpu grid {}` to go on with that one",
                    folder.display(),
                    folder.display()
                )));
            }
            if !retask {
                self.runs_per_task = held.runs_per_task;
            }
            if held == self {
                return Ok(self);
            }
        } else if folder.join(names::CONFIG).exists() {
            return Err(Error::Config(format!(
                "{} holds a training run, not a grid; pass another --out",
                folder.display()
            )));
        }
        std::fs::create_dir_all(folder).map_err(Error::io("create the grid folder", folder))?;
        let text = toml::to_string(&self).map_err(|e| Error::Config(format!("cannot write {GRID_FILE}: {e}")))?;
        let header = "# A grid of iterdiayn-gpu runs: `iterdiayn-gpu grid FOLDER` trains what is not yet trained,\n\
                      # `iterdiayn-gpu table FOLDER` prints its results. Each run's settings are in [runs.config].\n";
        crate::run::write_atomic(&path, format!("{header}{text}").as_bytes())?;
        Ok(self)
    }

    /// The Slurm array tasks the grid is split into.
    pub fn tasks(&self) -> usize {
        self.runs.len().div_ceil(self.runs_per_task)
    }

    /// The runs of array task `task`.
    pub fn task_runs(&self, task: usize) -> Result<std::ops::Range<usize>> {
        if task >= self.tasks() {
            return Err(Error::Config(format!(
                "--task {task} is out of range: this grid has {} tasks (0 to {}) of {} runs each",
                self.tasks(),
                self.tasks() - 1,
                self.runs_per_task
            )));
        }
        let start = task * self.runs_per_task;
        Ok(start..(start + self.runs_per_task).min(self.runs.len()))
    }

    /// The first run's settings: what they share with every run of the grid (see
    /// [`TrainConfig::shared_part`]) is the grid's device, environment and networks.
    pub fn first(&self) -> &TrainConfig {
        &self.runs[0].config
    }
}

/// A swept setting and its value as `--sweep` takes them (`min-rounds-mult=1.5`).
fn swept_as_given(setting: &str, value: &str) -> String {
    format!("{}={value}", setting.replace('_', "-"))
}

/// Where `setting` takes a number and `value` is none of its kind, that said as the flags say
/// it (`--interval takes a whole number, 0 or more, not 'ten'`); None for settings of other kinds.
fn not_a_number(setting: &str, value: &str) -> Option<String> {
    let kind = if fits(setting, "0.5") {
        crate::error::NUMBER
    } else if fits(setting, "1") {
        crate::error::WHOLE_NUMBER
    } else {
        return None;
    };
    Some(crate::error::wrong_kind(&flag(setting), value, kind))
}

/// Whether `value` reads as the type `setting` takes (for the error of a bad sweep).
fn fits(setting: &str, value: &str) -> bool {
    let mut t = TrainConfig::default().to_table();
    t.insert(setting.to_string(), toml_value(value));
    toml::Value::Table(t).try_into::<TrainConfig>().is_ok()
}

/// Whether `name` is a plain folder name: letters, digits and `. _ - +`, not `.` or `..` (so no
/// separator, no absolute path, no way out of the folder it is joined to).
pub fn is_folder_name(name: &str) -> bool {
    !name.is_empty() && name != "." && name != ".." && is_name_text(name)
}

/// Whether `text` is made only of what a folder name of a grid may hold: letters, digits and
/// `. _ - +`.
fn is_name_text(text: &str) -> bool {
    text.chars().all(|c| c.is_ascii_alphanumeric() || "._-+".contains(c))
}

/// Where the run in `dir` stands: finished when its checkpoint holds all of `episodes`, or,
/// where no checkpoint is left (a clone holding only the small files), when its `log.jsonl`
/// says it ended with them and its `metrics.csv` holds them.
pub fn status(dir: &Path, episodes: usize) -> RunStatus {
    match crate::run::checkpoint::saved_rounds(dir) {
        Some(r) if r >= episodes => RunStatus::Finished,
        Some(r) => RunStatus::Stopped(r),
        None if finished_by_small_files(dir, episodes) => RunStatus::Finished,
        None => RunStatus::Fresh,
    }
}

/// Whether the small files of the run in `dir` say it finished `episodes` rounds: its log's
/// last `end` event counts them all, and its metrics.csv has a row for each.
fn finished_by_small_files(dir: &Path, episodes: usize) -> bool {
    if !dir.join(names::CONFIG).exists() || !dir.join(names::SCHEDULE).exists() {
        return false;
    }
    let ended = crate::files::read_text(dir.join(names::LOG)).is_ok_and(|log| {
        log.lines()
            .rev()
            .filter_map(|l| serde_json::from_str::<serde_json::Value>(l).ok())
            .find(|v| v["event"] == "end")
            .is_some_and(|end| end["rounds"].as_u64().is_some_and(|r| r as usize >= episodes))
    });
    let rows = crate::files::read_text(dir.join(names::METRICS))
        .map_or(0, |m| m.lines().filter(|l| !l.trim().is_empty()).count().saturating_sub(1));
    ended && rows >= episodes
}

/// The run folders of `paths` together, each grid folder standing for its runs; a run reached
/// twice (named twice, or by a folder and by its grid) is refused, as it would count twice in
/// every mean and spread.
pub fn run_folders_of(paths: &[PathBuf]) -> Result<Vec<PathBuf>> {
    let mut dirs: Vec<PathBuf> = Vec::new();
    let mut seen: Vec<PathBuf> = Vec::new();
    for path in paths {
        for dir in run_folders(path)? {
            let canonical = std::fs::canonicalize(&dir).map_err(Error::io("find", &dir))?;
            if let Some(at) = seen.iter().position(|s| *s == canonical) {
                return Err(Error::Config(format!(
                    "the run in {} is given twice (also as {}); it would count twice in every mean, so name it once",
                    dir.display(),
                    dirs[at].display()
                )));
            }
            seen.push(canonical);
            dirs.push(dir);
        }
    }
    Ok(dirs)
}

/// The run folders of `path`: the runs of a grid folder (those that exist), or `path` itself
/// where it is a run's folder (ours, or a published run's).
pub fn run_folders(path: &Path) -> Result<Vec<PathBuf>> {
    if !path.join(GRID_FILE).exists() {
        if path.join(names::CONFIG).is_file() || crate::results::published::is_published(path) {
            return Ok(vec![path.to_path_buf()]);
        }
        return Err(Error::Config(match path.exists() {
            false => format!("{} does not exist: give a run folder or a grid folder", path.display()),
            true => format!(
                "{} is neither a run folder nor a grid folder: it has no {} and no {GRID_FILE}",
                path.display(),
                names::CONFIG
            ),
        }));
    }
    let grid = Grid::load(path)?;
    let dirs: Vec<PathBuf> =
        grid.runs.iter().map(|r| path.join(&r.dir)).filter(|d| d.join(names::CONFIG).exists()).collect();
    if dirs.is_empty() {
        return Err(Error::Config(format!("the grid in {} has no run trained yet", path.display())));
    }
    Ok(dirs)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn request<'a>(base: &'a TrainConfig, methods: &'a [Method], sweeps: &'a [String]) -> GridRequest<'a> {
        GridRequest { base, methods, seeds: &[0, 1], sweeps, runs_per_task: 3 }
    }

    #[test]
    fn a_grid_is_every_combination_with_seeds_innermost() {
        let base = TrainConfig { env: iterdiayn_envs::EnvId::MountainCar, ..TrainConfig::default() };
        let sweeps = ["threshold=0.5,0.7".to_string()];
        let grid = Grid::plan(&request(&base, &[Method::Diverse1, Method::Naive], &sweeps)).unwrap();
        let dirs: Vec<&str> = grid.runs.iter().map(|r| r.dir.as_str()).collect();
        // Naive never reads the threshold: its runs are trained once, and planning says so.
        assert_eq!(
            dirs,
            [
                "diverse1__threshold-0.5__seed-0",
                "diverse1__threshold-0.5__seed-1",
                "diverse1__threshold-0.7__seed-0",
                "diverse1__threshold-0.7__seed-1",
                "naive__seed-0",
                "naive__seed-1",
            ]
        );
        assert_eq!(grid.notes, ["naive ignores --threshold: its runs are trained once, not once per value"]);
        // A bad value is refused even where no run reads it.
        for (sweep, method, says) in [
            (
                "threshold=nan",
                Method::Naive,
                "--sweep threshold=nan (which naive ignores): --threshold must be a finite number",
            ),
            ("window=0", Method::Naive, "--sweep window=0 (which naive ignores): --window must be at least 1"),
            (
                "interval=-1",
                Method::Diverse1,
                "--sweep interval=-1: --interval takes a whole number, 0 or more, not '-1'",
            ),
        ] {
            let sweeps = [sweep.to_string()];
            let Err(err) = Grid::plan(&request(&base, &[method], &sweeps)) else { panic!("{sweep} was taken") };
            let err = err.to_string();
            assert!(err.contains(says), "{sweep}: {err}");
        }
        let run = &grid.runs[3];
        assert_eq!((run.config.method, run.config.seed, run.config.threshold), (Method::Diverse1, 1, Some(0.7)));
        assert_eq!(run.config.env, iterdiayn_envs::EnvId::MountainCar);
        assert!(grid.runs.iter().all(|r| r.config.shared_part() == grid.first().shared_part()));
        // Four runs per task: 6 runs make tasks of 4 and 2.
        let grid = Grid { runs_per_task: 4, ..grid };
        assert_eq!(grid.tasks(), 2);
        assert_eq!(grid.task_runs(1).unwrap(), 4..6);
        assert!(grid.task_runs(2).unwrap_err().to_string().contains("out of range"));
        // grid.toml reads back to the same grid (its notes are for the planning only).
        let text = toml::to_string(&grid).unwrap();
        assert_eq!(toml::from_str::<Grid>(&text).unwrap(), Grid { notes: Vec::new(), ..grid });
    }

    #[test]
    fn bad_grids_get_one_sentence_naming_what_is_wrong() {
        let base = TrainConfig::default();
        let err = |methods: &[Method], sweeps: &[&str]| {
            let sweeps: Vec<String> = sweeps.iter().map(|s| s.to_string()).collect();
            Grid::plan(&request(&base, methods, &sweeps)).unwrap_err().to_string()
        };
        let one = &[Method::Naive];
        assert!(err(&[], &[]).contains("--methods is empty"));
        assert!(err(one, &["hidden=64,128"]).contains("--hidden shapes the networks"));
        assert!(err(one, &["max-skills=5,10"]).contains("every run of a grid shares"));
        assert!(err(one, &["nonsense=1"]).contains("there is no setting --nonsense"));
        assert!(err(one, &["threshold"]).contains("give a setting and its values"));
        assert!(err(one, &["=0.5,0.7"]).contains("give the setting's name before '='"));
        assert!(err(one, &["--=1"]).contains("give the setting's name before '='"));
        assert!(err(one, &["threshold=0.5,"]).contains("a value is empty"));
        assert!(err(one, &["threshold=a/b"]).contains("folder name"));
        // A value of the wrong kind is said as a flag's would be, the setting as it was given.
        assert!(err(one, &["interval=ten"])
            .ends_with("--sweep interval=ten: --interval takes a whole number, 0 or more, not 'ten'"));
        assert!(err(one, &["interval=-1"]).ends_with("--interval takes a whole number, 0 or more, not '-1'"));
        assert!(err(one, &["threshold=a"]).ends_with("--sweep threshold=a: --threshold takes a number, not 'a'"));
        let huge = err(one, &["skills=99999999999999999999"]);
        assert!(huge.ends_with("--skills 99999999999999999999 is too large a number for it"), "{huge}");
        assert!(err(one, &["rules=foo"]).contains("unknown variant `foo`"));
        assert!(
            err(&[Method::Baseline], &["min-rounds-mult=inf"]).contains("--sweep min-rounds-mult=inf (which baseline")
        );
        assert!(err(one, &["interval=0"]).contains("--interval must be at least 1"));
        assert!(err(one, &["seed=1,2"]).contains("--seeds"));
        assert!(err(&[Method::Naive, Method::Naive], &[]).contains("twice"));
    }
}
