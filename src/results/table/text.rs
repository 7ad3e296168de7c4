//! The results table written out: Markdown for the terminal and the documents, CSV for
//! plotting elsewhere; the fine-tunes', the coverage and the per-skill tables beside it.

use super::{groups, return_at, Row, RunResult, Spread, BUDGET_POINTS};
use crate::config::TrainConfig;
use crate::run::provenance::Provenance;

/// Each evaluated run's state coverage as Markdown: a row per run, the cells of all its skills'
/// evaluation episodes together, then a column per skill.
pub fn coverage_markdown(runs: &[RunResult]) -> Option<String> {
    let evaluated: Vec<(&RunResult, &(usize, Vec<usize>))> =
        runs.iter().filter_map(|r| r.eval_coverage.as_ref().map(|c| (r, c))).collect();
    let widest = evaluated.iter().map(|(_, (_, per))| per.len()).max()?;
    let mut s = format!(
        "| run | all skills |{}\n|---|---|{}\n",
        (0..widest).map(|k| format!(" skill {k} |")).collect::<String>(),
        "---|".repeat(widest)
    );
    for (r, (all, per)) in evaluated {
        let cells: String = (0..widest).map(|k| per.get(k).map_or(" |".into(), |x| format!(" {x} |"))).collect();
        s.push_str(&format!("| {} | {all} |{cells}\n", r.dir.display()));
    }
    Some(s)
}

/// Each evaluated run's per-skill mean returns as Markdown: a row per run, a column per skill.
pub fn per_skill_markdown(runs: &[RunResult]) -> String {
    let evaluated: Vec<&RunResult> = runs.iter().filter(|r| !r.eval_skills.is_empty()).collect();
    let widest = evaluated.iter().map(|r| r.eval_skills.len()).max().unwrap_or(0);
    let mut s = format!(
        "| run |{}\n|---|{}\n",
        (0..widest).map(|k| format!(" skill {k} |")).collect::<String>(),
        "---|".repeat(widest)
    );
    for r in evaluated {
        let cells: String =
            (0..widest).map(|k| r.eval_skills.get(k).map_or(" |".into(), |x| format!(" {x:.2} |"))).collect();
        s.push_str(&format!("| {} |{cells}\n", r.dir.display()));
    }
    s
}
/// The fine-tunes of `runs` (from-scratch runs among them) as a table: a row per group (as
/// [`groups`] makes them), each run's return after 10 %, 50 % and 100 % of its budget, mean ±
/// the sample standard deviation over the row's runs. None without a fine-tune.
pub fn finetune_markdown(runs: &[RunResult]) -> Option<String> {
    let tunes: Vec<&RunResult> = runs.iter().filter(|r| r.cfg.finetune.is_some()).collect();
    if tunes.is_empty() {
        return None;
    }
    let made: Vec<(&TrainConfig, &Provenance)> = tunes.iter().map(|r| (&r.cfg, &r.provenance)).collect();
    let points: Vec<String> = BUDGET_POINTS.iter().map(|f| format!("return at {:.0} %", f * 100.0)).collect();
    let mut s = format!("| env | fine-tune | runs | episodes | {} |\n|{}\n", points.join(" | "), "---|".repeat(7));
    for (env, label, members) in groups(&made) {
        let g: Vec<&RunResult> = members.iter().map(|&i| tunes[i]).collect();
        let cells: Vec<String> = BUDGET_POINTS
            .iter()
            .map(|&f| {
                let at: Vec<f64> = g.iter().filter_map(|r| return_at(&r.returns, r.cfg.episodes, f)).collect();
                match at.len() {
                    0 => "—".into(),
                    n if n < g.len() => {
                        format!("{} ({n} of {} runs there)", shown(Spread::of(at.into_iter())), g.len())
                    }
                    _ => shown(Spread::of(at.into_iter())),
                }
            })
            .collect();
        s.push_str(&format!("| {env} | {label} | {} | {} | {} |\n", g.len(), g[0].cfg.episodes, cells.join(" | ")));
    }
    Some(s)
}

/// A figure as the table shows it: the mean ± the sample standard deviation over the row's
/// runs, the mean alone for one run.
fn shown(x: Spread) -> String {
    if x.n > 1 {
        format!("{:.2} ± {:.2}", x.mean, x.std)
    } else {
        format!("{:.2}", x.mean)
    }
}

/// A Top-3 cell, marked with `*` when some run had fewer than three skills to average.
fn shown_top3(x: Spread, short: usize) -> String {
    if short > 0 {
        format!("{} *", shown(x))
    } else {
        shown(x)
    }
}

/// The sentence under a table that marks a Top-3 with `*`, when one does.
pub fn top3_note(rows: &[Row]) -> Option<String> {
    let short: usize = rows.iter().map(|r| r.train.short_top3 + r.eval.map_or(0, |(e, _)| e.short_top3)).sum();
    (short > 0).then(|| {
        "* some of the row's runs had fewer than three skills with a return: their Top-3 averages those they had".into()
    })
}

/// The table's header and cells as text: each figure as mean ± sample std over the row's runs.
pub fn cells(rows: &[Row]) -> (Vec<&'static str>, Vec<Vec<String>>) {
    let eval = rows.iter().any(|r| r.eval.is_some());
    let mut h = vec!["env", "method", "runs", "skills", "top1", "top3", "average"];
    if eval {
        h.extend(["evaluated", "eval_top1", "eval_top3", "eval_average"]);
    }
    let f = shown;
    let body = rows
        .iter()
        .map(|r| {
            let runs = match r.stopped_early {
                0 => r.runs.to_string(),
                k => format!("{} ({k} stopped early)", r.runs),
            };
            let mut c = vec![
                r.env.clone(),
                r.label.clone(),
                runs,
                f(r.skills),
                f(r.train.top1),
                shown_top3(r.train.top3, r.train.short_top3),
                f(r.train.average),
            ];
            match (eval, r.eval) {
                (true, Some((e, n))) => {
                    c.extend([n.to_string(), f(e.top1), shown_top3(e.top3, e.short_top3), f(e.average)])
                }
                (true, None) => c.extend(["0".into(), "—".into(), "—".into(), "—".into()]),
                (false, _) => {}
            }
            c
        })
        .collect();
    (h, body)
}

/// The table as Markdown: each figure as mean ± sample std over the row's runs.
pub fn markdown(rows: &[Row]) -> String {
    let (h, body) = cells(rows);
    let mut s = format!("| {} |\n|{}\n", h.join(" | "), "---|".repeat(h.len()));
    for c in body {
        s.push_str(&format!("| {} |\n", c.join(" | ")));
    }
    if let Some(note) = top3_note(rows) {
        s.push_str(&format!("\n{note}\n"));
    }
    s
}

/// The table as CSV, full precision, each figure's mean and std in columns of their own.
pub fn csv(rows: &[Row]) -> String {
    let eval = rows.iter().any(|r| r.eval.is_some());
    let figures = ["skills", "top1", "top3", "average"];
    let mut h: Vec<String> = ["env", "method", "runs", "stopped_early"].map(String::from).to_vec();
    h.extend(figures.iter().flat_map(|f| [f.to_string(), format!("{f}_std")]));
    h.push("top3_short_runs".into());
    if eval {
        h.push("evaluated".into());
        h.extend(figures[1..].iter().flat_map(|f| [format!("eval_{f}"), format!("eval_{f}_std")]));
        h.push("eval_top3_short_runs".into());
    }
    let mut s = format!("{}\n", h.join(","));
    // The sample standard deviation; empty for one run.
    let pair = |x: Spread| [x.mean.to_string(), if x.n > 1 { x.std.to_string() } else { String::new() }];
    for r in rows {
        let label = if r.label.contains(',') { format!("\"{}\"", r.label) } else { r.label.clone() };
        let mut c = vec![r.env.clone(), label, r.runs.to_string(), r.stopped_early.to_string()];
        for x in [r.skills, r.train.top1, r.train.top3, r.train.average] {
            c.extend(pair(x));
        }
        c.push(r.train.short_top3.to_string());
        match (eval, r.eval) {
            (true, Some((e, n))) => {
                c.push(n.to_string());
                for x in [e.top1, e.top3, e.average] {
                    c.extend(pair(x));
                }
                c.push(e.short_top3.to_string());
            }
            (true, None) => c.extend(std::iter::once("0".to_string()).chain(std::iter::repeat_n(String::new(), 7))),
            (false, _) => {}
        }
        s.push_str(&format!("{}\n", c.join(",")));
    }
    s
}
