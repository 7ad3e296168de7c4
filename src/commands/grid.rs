//! `iterdiayn-gpu grid`: plan a grid and train it here in passes that share the run axis, go on
//! with one that stopped, train one Slurm array task's runs, or write the Slurm job array.

use std::path::{Path, PathBuf};

use crate::cli::GridArgs;
use crate::config::TrainConfig;
use crate::device::{self, Device};
use crate::error::{Error, Result};
use crate::grid::{self, Grid, GridRequest, RunStatus};
use crate::run::{self, signals};

/// Runs side by side in one pass on the CPU unless `--runs-per-pass` says otherwise: there,
/// each run's products already keep both cores busy, and runs side by side share the cache
/// (see docs/performance-history.md for the measurement).
pub const CPU_RUNS_PER_PASS: usize = 1;

/// The script a grid's Slurm job array runs, in the grid folder.
const SBATCH_FILE: &str = "grid.sbatch";

/// `iterdiayn-gpu grid`.
pub fn grid(args: &GridArgs) -> Result<()> {
    let (folder, grid) = match &args.folder {
        Some(folder) => (folder.clone(), Grid::load(folder)?),
        None => {
            let Some(out) = args.cfg.out.clone() else {
                return Err(Error::Config(
                    "grid needs --out FOLDER, the folder that holds grid.toml and one folder per run".into(),
                ));
            };
            let planned = match (&args.plan, &args.finetune) {
                (Some(plan), _) => Grid::from_plan(plan, &args.cfg, &args.given, args.runs_per_task)?,
                (None, Some(source)) => {
                    let choice = args.tune.choice(args.given.iter().any(|g| g == "alpha"))?;
                    let seeds = args.given.iter().any(|g| g == "seeds").then_some(&args.seeds[..]);
                    Grid::finetunes(source, &args.cfg, &args.given, &choice, seeds, args.runs_per_task)?
                }
                (None, None) => {
                    let request = GridRequest {
                        base: &args.cfg,
                        methods: &args.methods,
                        seeds: &args.seeds,
                        sweeps: &args.sweep,
                        runs_per_task: args.runs_per_task,
                    };
                    Grid::plan(&request)?
                }
            };
            // A bad environment name is caught before anything is written (each made once).
            let mut envs = Vec::new();
            for run in &planned.runs {
                if !envs.contains(&run.config.env) {
                    envs.push(run.config.env);
                }
            }
            for env in envs {
                env.spec(iterdiayn_envs::EnvOptions::default())?;
            }
            if args.slurm {
                slurm_settings(args)?;
                // The folder too, before grid.toml is written into it.
                SlurmPaths::of(&out)?;
            }
            for note in &planned.notes {
                eprintln!("{note}");
            }
            let grid = planned.write_or_match(&out, args.slurm)?;
            (out, grid)
        }
    };
    if let Some(k) = args.runs_per_pass {
        crate::bounds::check("--runs-per-pass", k as u64)?;
    }
    if args.slurm {
        return write_sbatch(&folder, &grid, args);
    }
    let range = match args.task {
        Some(task) => grid.task_runs(task)?,
        None => 0..grid.runs.len(),
    };
    let again = match args.task {
        Some(task) => format!("iterdiayn-gpu grid --task {task} {}", folder.display()),
        None => format!("iterdiayn-gpu grid {}", folder.display()),
    };
    train_runs(&folder, &grid, range, args.runs_per_pass).map_err(|e| match e {
        Error::Stopped { signal, message } => {
            Error::Stopped { signal, message: format!("{message}\nthe grid goes on where it stopped with: {again}") }
        }
        e => e,
    })
}

/// Train runs `range` of `grid`: finished runs are left alone, stopped ones resumed one by
/// one, and the rest trained side by side, `per_pass` at a time.
fn train_runs(folder: &Path, grid: &Grid, range: std::ops::Range<usize>, per_pass: Option<usize>) -> Result<()> {
    let (mut fresh, mut stopped, mut finished) = (Vec::new(), Vec::new(), 0);
    for i in range.clone() {
        let run = &grid.runs[i];
        let dir = folder.join(&run.dir);
        match grid::status(&dir, run.config.episodes) {
            RunStatus::Finished => finished += 1,
            RunStatus::Stopped(_) => stopped.push(i),
            RunStatus::Fresh => {
                set_aside_unresumable(&dir)?;
                fresh.push(i);
            }
        }
    }
    let shared = grid.first();
    let (device, why) = device::resolve(shared.device)?;
    let per_pass = per_pass
        .unwrap_or(match device {
            Device::Cpu => CPU_RUNS_PER_PASS,
            #[cfg(feature = "gpu")]
            Device::Gpu(_) => fresh.len(),
        })
        .clamp(1, fresh.len().max(1));
    crate::commands::train::check_memory(&TrainConfig { runs: per_pass, ..shared.clone() })?;
    eprintln!("device: {why}");
    eprintln!(
        "grid {}: runs {}..{} of {}: {finished} finished, {} to resume, {} to train, {per_pass} side by side",
        folder.display(),
        range.start,
        range.end,
        grid.runs.len(),
        stopped.len(),
        fresh.len()
    );
    signals::install();
    for &i in &stopped {
        let run = &grid.runs[i];
        let dir = folder.join(&run.dir);
        eprintln!("resuming {}", dir.display());
        let plan = folder.join(crate::grid::GRID_FILE);
        crate::on_device!(&device, be => drop(crate::train::resume(&run.config, be, &dir, &plan)?));
    }
    // Runs side by side share one agent and one set of copies, so a pass holds runs whose shared
    // settings, as their rules make them, are alike.
    let mut alike: Vec<(TrainConfig, Vec<usize>)> = Vec::new();
    for &i in &fresh {
        let key = grid.runs[i].config.in_force().shared_part();
        match alike.iter_mut().find(|(k, _)| *k == key) {
            Some((_, group)) => group.push(i),
            None => alike.push((key, vec![i])),
        }
    }
    for pass in alike.iter().flat_map(|(_, group)| group.chunks(per_pass)) {
        let cfgs: Vec<TrainConfig> = pass.iter().map(|&i| grid.runs[i].config.clone()).collect();
        let paths: Vec<PathBuf> = pass.iter().map(|&i| folder.join(&grid.runs[i].dir)).collect();
        crate::commands::train::train_fresh(cfgs, &device, &why, &paths)?;
    }
    Ok(())
}

/// A run folder that holds rounds but no checkpoint (a run killed before its first) cannot be
/// resumed: it is moved aside, kept, so the run can start afresh in its place.
fn set_aside_unresumable(dir: &Path) -> Result<()> {
    if !dir.exists() {
        return Ok(());
    }
    // A run another process has begun there and not yet checkpointed is not moved from under it.
    drop(run::RunLock::take(dir)?);
    if run::discard_if_unstarted(dir) {
        return Ok(());
    }
    let aside = (1..)
        .map(|k| {
            dir.with_file_name(format!("{}.unresumable-{k}", dir.file_name().unwrap_or_default().to_string_lossy()))
        })
        .find(|p| !p.exists())
        .unwrap_or_else(|| unreachable!("some name is free"));
    std::fs::rename(dir, &aside).map_err(Error::io("move aside", dir))?;
    eprintln!(
        "{} had rounds but no checkpoint to resume from; kept as {}, and the run starts afresh",
        dir.display(),
        aside.display()
    );
    Ok(())
}

/// A Slurm setting passed through to `#SBATCH`: one word of safe characters.
fn sbatch_value(flag: &str, value: &str) -> Result<String> {
    if value.is_empty() || !value.chars().all(|c| c.is_ascii_alphanumeric() || ":-_,.=".contains(c)) {
        return Err(Error::Config(format!(
            "{flag} {value:?} is not a Slurm value this command passes on (letters, digits and : - _ , . = only)"
        )));
    }
    Ok(value.to_string())
}

/// Whether `time` is one of the forms Slurm's `--time` takes: minutes, MM:SS, HH:MM:SS, D-HH,
/// D-HH:MM or D-HH:MM:SS, each part digits.
fn is_slurm_time(time: &str) -> bool {
    let (days, rest) = match time.split_once('-') {
        Some((d, r)) => (Some(d), r),
        None => (None, time),
    };
    let parts: Vec<&str> = rest.split(':').collect();
    let digits = |s: &str| !s.is_empty() && s.chars().all(|c| c.is_ascii_digit());
    days.is_none_or(digits) && parts.iter().all(|p| digits(p)) && parts.len() <= 3
}

/// The `#SBATCH` lines of the Slurm settings given, each checked for its form and its sense.
fn slurm_settings(args: &GridArgs) -> Result<Vec<String>> {
    if let Some(time) = args.time.as_deref().filter(|t| !is_slurm_time(t)) {
        return Err(Error::Config(format!(
            "--time {time:?} is not a Slurm time limit (minutes, MM:SS, HH:MM:SS, D-HH, D-HH:MM or D-HH:MM:SS)"
        )));
    }
    for (flag, n) in [("--gpus-per-task", args.gpus_per_task), ("--cpus-per-task", args.cpus_per_task)] {
        if let Some(n) = n {
            crate::bounds::check(flag, n as u64)?;
        }
    }
    let given = [
        ("--partition", args.partition.clone()),
        ("--time", args.time.clone()),
        ("--gpus-per-task", args.gpus_per_task.map(|g| g.to_string())),
        ("--cpus-per-task", args.cpus_per_task.map(|c| c.to_string())),
    ];
    given
        .into_iter()
        .filter_map(|(flag, value)| value.map(|v| sbatch_value(flag, &v).map(|v| format!("#SBATCH {flag}={v}"))))
        .collect()
}

/// Text quoted for a POSIX shell, the one form every user value of a generated script takes;
/// refused when it holds a control character (a newline among them), which no quoting keeps
/// out of a `#SBATCH` line or a comment.
fn shell_quote(what: &str, text: &str) -> Result<String> {
    if let Some(c) = text.chars().find(|c| c.is_control()) {
        return Err(Error::Config(format!(
            "{what} {text:?} holds the control character {c:?}, which a job script cannot carry; give another"
        )));
    }
    Ok(format!("'{}'", text.replace('\'', r"'\''")))
}

/// The paths a grid's job script names, each in the form the script carries it, or the reason
/// the folder cannot be named there.
struct SlurmPaths {
    /// The grid folder, absolute.
    folder: PathBuf,
    /// It, and this program, quoted for the shell.
    folder_q: String,
    exe_q: String,
    /// The array tasks' output files, for an `#SBATCH` line.
    output: String,
}

impl SlurmPaths {
    fn of(folder: &Path) -> Result<Self> {
        let folder = std::path::absolute(folder).map_err(Error::io("find the absolute path of", folder))?;
        let exe = std::env::current_exe().map_err(Error::io("find the path of", "this program"))?;
        let (folder_q, exe_q) = (
            shell_quote("the grid folder", &folder.display().to_string())?,
            shell_quote("this program's path", &exe.display().to_string())?,
        );
        // Slurm reads `#SBATCH` lines unquoted, to the first line that is not one: the output
        // path goes there in the quoted form Slurm takes, and no user text goes into a comment.
        let output = format!("{}/slurm-%A_%a.out", folder.display());
        if output.contains(['"', ' ', '\\']) {
            return Err(Error::Config(format!(
                "the grid folder {} holds a space, a quote or a backslash, which Slurm's --output cannot carry; give another --out",
                folder.display()
            )));
        }
        Ok(Self { folder, folder_q, exe_q, output })
    }
}

/// Write the job array script that trains `grid`, one array task per `runs_per_task` runs, and
/// print how to submit it.
fn write_sbatch(folder: &Path, grid: &Grid, args: &GridArgs) -> Result<()> {
    let SlurmPaths { folder, folder_q, exe_q, output } = SlurmPaths::of(folder)?;
    let mut lines = vec![
        "#!/bin/bash".to_string(),
        format!("# The Slurm job array of a grid of {} runs (its folder: the last line).", grid.runs.len()),
        "#SBATCH --job-name=iterdiayn-grid".into(),
        format!("#SBATCH --array=0-{}", grid.tasks() - 1),
        format!("#SBATCH --output={output}"),
    ];
    lines.extend(slurm_settings(args)?);
    let per_pass = args.runs_per_pass.map(|k| format!(" --runs-per-pass {k}")).unwrap_or_default();
    lines.push("set -eu".into());
    lines.push(format!("exec {exe_q} grid --task \"$SLURM_ARRAY_TASK_ID\"{per_pass} {folder_q}"));
    let path = folder.join(SBATCH_FILE);
    run::write_atomic(&path, format!("{}\n", lines.join("\n")).as_bytes())?;
    eprintln!(
        "wrote {} ({} array tasks of up to {} runs); submit it with:",
        path.display(),
        grid.tasks(),
        grid.runs_per_task
    );
    println!("sbatch {}", shell_quote("the job script's path", &path.display().to_string())?);
    Ok(())
}
