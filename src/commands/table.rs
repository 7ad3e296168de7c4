//! `iterdiayn-gpu table`: the paper's results table from run directories.

use std::path::Path;

use crate::cli::TableArgs;
use crate::error::{Error, Result};
use crate::results::table as results;
use crate::run;

/// `iterdiayn-gpu table`.
pub fn table(args: &TableArgs) -> Result<()> {
    crate::bounds::check("--eval-episodes", args.eval_episodes as u64)?;
    if let Some(path) = &args.csv {
        check_csv_target(path)?;
    }
    let mut runs = Vec::new();
    // A grid folder stands for each of its runs.
    for dir in &crate::grid::run_folders_of(&args.runs)? {
        let mut r = results::read_run(dir)?;
        if args.eval {
            // A run that cannot be evaluated (no checkpoint yet) still has its training figures.
            if let Err(e) = results::eval_run(&mut r, args.eval_episodes, args.eval_actions, args.eval_seed) {
                eprintln!("not evaluated: {}: {e}", dir.display());
            }
        }
        runs.push(r);
    }
    // Fine-tunes have a table of their own: one skill's return as its budget is spent.
    let (tunes, runs): (Vec<_>, Vec<_>) = runs.into_iter().partition(|r| r.cfg.finetune.is_some());
    let rows = results::rows(&runs);
    // Written before anything is printed, so that a CSV that cannot be written leaves one
    // sentence on the terminal, not a table that reads as done and then the refusal.
    if let Some(path) = &args.csv {
        run::write_atomic(path, results::csv(&rows).as_bytes())?;
    }
    if !runs.is_empty() || tunes.is_empty() {
        print!("{}", results::markdown(&rows));
    }
    if let Some(table) = results::finetune_markdown(&tunes) {
        let gap = if runs.is_empty() { "" } else { "\n" };
        print!(
            "{gap}Fine-tunes on the environment's reward: each run's mean return over the tenth of its budget before each point.\n\n{table}"
        );
    }
    if args.per_skill {
        print!(
            "\nEach skill's mean return over {} evaluation episodes:\n\n{}",
            args.eval_episodes,
            results::per_skill_markdown(&runs)
        );
    }
    if let Some(table) = results::coverage_markdown(&runs) {
        print!(
            "\nState coverage of the evaluation episodes ({} per skill): distinct 1 m cells of the ground the body stood in, all skills together and each skill's.\n\n{table}",
            args.eval_episodes
        );
    }
    Ok(())
}

/// Refuses a `--csv` that names a folder, or a file that a run, a grid or a published run keeps
/// in its folder (`table --csv RUN/metrics.csv` would replace the run's rounds with the table).
fn check_csv_target(path: &Path) -> Result<()> {
    if path.is_dir() {
        return Err(Error::Config(format!(
            "--csv {} is a folder; give the file to write the table into",
            path.display()
        )));
    }
    let name = path.file_name().and_then(|n| n.to_str()).unwrap_or_default();
    let folder = crate::files::folder_of(path);
    let kept = (folder.join(run::names::CONFIG).is_file() && run::is_run_file(name))
        || name == crate::grid::GRID_FILE
        || (crate::results::published::is_published(folder)
            && [crate::results::published::PARAMS_FILE, crate::results::published::EPISODES_FILE].contains(&name));
    if kept && path.exists() {
        return Err(Error::Config(format!(
            "--csv {} is a file the run in {} keeps; write the table elsewhere",
            path.display(),
            folder.display()
        )));
    }
    Ok(())
}
