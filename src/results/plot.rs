//! `iterdiayn-gpu plot`: the paper's figures from run directories (and grid folders), each
//! method's mean over seeds with its min–max band, as PNG and SVG, and the numbers behind each
//! figure as CSV.
//!
//! Figures, x = episode (round):
//! - `skills`: the number of active skills (the paper's Figure 3);
//! - `best_return`: the best active skill's maximum environment return so far (Figure 4);
//! - `pseudo_reward`: the episode's mean DIAYN pseudo-reward log q(z|s') + ln n (ours only: the
//!   published runs did not log it);
//! - `diverse1`, `diverse2`: the Diverse metrics each round (Figure 1), for the runs that compute
//!   them;
//! - `running_log_q`: the published code's "Running logq(z|s)", without + ln n, for runs under
//!   reference rules: the curve of the paper's Figures 5 and 6;
//! - `finetune_return`: each round's environment return of the fine-tunes (and of the runs from
//!   scratch beside them), whose skill metrics are left out of the figures above.
//!
//! The published runs (docs/reproduction/published) are read beside ours and drawn as groups
//! of their own, labelled published.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::config::{Method, Rules, TrainConfig};
use crate::error::{Error, Result};
use crate::results::published;
use crate::run::names;
use crate::run::provenance::Provenance;
use crate::run::tables::{self, Table};

/// Pixel size of every figure's chart; its legend goes below it, a line per curve.
pub const SIZE: (u32, u32) = (1000, 620);

/// Height of one legend line under a chart.
pub const LEGEND_LINE: u32 = 24;

/// One run's curves, one value per round in `metrics.csv` order.
#[derive(Debug, Clone)]
pub struct RunCurves {
    /// The folder.
    pub dir: PathBuf,
    /// The run's settings.
    pub cfg: TrainConfig,
    /// What made the run.
    pub provenance: Provenance,
    /// Active skills when each round's skill was drawn.
    pub skills: Vec<f64>,
    /// The best maximum return so far over the skills active in that round.
    pub best_return: Vec<f64>,
    /// The round's mean log q(z|s') + ln n, for runs that record it.
    pub pseudo_reward: Option<Vec<f64>>,
    /// The Diverse1 metric, for runs that compute it.
    pub diverse1: Option<Vec<f64>>,
    /// The Diverse2 metric, for runs that compute it.
    pub diverse2: Option<Vec<f64>>,
    /// The running log q(z|s), for runs under reference rules that record it.
    pub running_log_q: Option<Vec<f64>>,
    /// Each round's environment return, for fine-tunes (their one skill's learning curve).
    pub task_return: Option<Vec<f64>>,
    /// Distinct 1 m ground cells visited so far, for runs that count them.
    pub coverage: Option<Vec<f64>>,
}

/// The curves of the published run in `dir`.
fn published_curves(dir: &Path) -> Result<RunCurves> {
    let run = published::load(dir)?;
    let best = run.max_returns();
    let best_return = run
        .episodes
        .iter()
        .zip(&best)
        .map(|(e, b)| b.iter().take(e.n_skills).flatten().copied().fold(f64::NEG_INFINITY, f64::max))
        .collect();
    let column = |pick: fn(&published::Episode) -> f64| run.episodes.iter().map(pick).collect::<Vec<f64>>();
    Ok(RunCurves {
        dir: dir.to_path_buf(),
        skills: column(|e| e.n_skills as f64),
        best_return,
        pseudo_reward: None,
        diverse1: Some(column(|e| e.diverse1)),
        diverse2: (run.cfg.method == Method::Diverse2).then(|| column(|e| e.diverse2)),
        running_log_q: Some(column(|e| e.running_log_q)),
        task_return: None,
        coverage: None,
        cfg: run.cfg,
        provenance: run.provenance,
    })
}

/// Read one run's curves from its `config.toml` and `metrics.csv` (or a published run's).
pub fn read_curves(dir: &Path) -> Result<RunCurves> {
    if published::is_published(dir) {
        return published_curves(dir);
    }
    let cfg = TrainConfig::load(&dir.join(names::CONFIG))?;
    let provenance = Provenance::load(dir)?;
    let m = Table::metrics(dir)?;
    let col = |name: &str| m.column(name);
    let (n_col, q_col, d1_col, d2_col) = (col("n_skills")?, col("log_q")?, col("diverse1")?, col("diverse2")?);
    let return_col = col("env_return")?;
    // A fine-tune's discriminator is left as it was: its skill metrics say nothing of it.
    let tune = cfg.finetune.is_some();
    let max_cols: Vec<usize> = (0..cfg.max_skills).map(|k| col(&tables::max_return(k))).collect::<Result<_>>()?;
    // Runs made before the column existed have none.
    let running_col = m.find("running_log_q").filter(|_| cfg.rules == Rules::Reference);
    let coverage_col = m.find("coverage");
    let mut c = RunCurves {
        dir: dir.to_path_buf(),
        skills: Vec::new(),
        best_return: Vec::new(),
        pseudo_reward: (!tune).then(Vec::new),
        diverse1: (!tune).then(Vec::new),
        diverse2: (cfg.method == Method::Diverse2).then(Vec::new),
        running_log_q: running_col.filter(|_| !tune).map(|_| Vec::new()),
        task_return: tune.then(Vec::new),
        coverage: coverage_col.map(|_| Vec::new()),
        cfg,
        provenance,
    };
    for (i, row) in m.rows.iter().enumerate() {
        let num = |j: usize| m.number(i, j);
        let n = num(n_col)?;
        let best = max_cols[..(n as usize).min(max_cols.len())]
            .iter()
            .filter(|&&j| !row[j].is_empty())
            .map(|&j| num(j))
            .collect::<Result<Vec<f64>>>()?
            .into_iter()
            .fold(f64::NEG_INFINITY, f64::max);
        c.skills.push(n);
        c.best_return.push(best);
        if let Some(r) = &mut c.task_return {
            r.push(num(return_col)?);
        }
        if let Some(q) = &mut c.pseudo_reward {
            q.push(num(q_col)? + n.ln());
        }
        // A run that does not compute Diverse1 (reference rules before every method summed it)
        // leaves the column blank, and has no such curve.
        match (&mut c.diverse1, row[d1_col].is_empty()) {
            (Some(d1), false) => d1.push(num(d1_col)?),
            (d1, _) => *d1 = None,
        }
        if let Some(d2) = &mut c.diverse2 {
            d2.push(num(d2_col)?);
        }
        if let (Some(q), Some(j)) = (&mut c.running_log_q, running_col) {
            q.push(num(j)?);
        }
        if let (Some(v), Some(j)) = (&mut c.coverage, coverage_col) {
            v.push(num(j)?);
        }
    }
    if c.skills.is_empty() {
        return Err(m.bad("it has no rounds"));
    }
    Ok(c)
}

/// The mean of the trailing `window` values at each point (fewer at the start).
pub fn trailing_mean(values: &[f64], window: usize) -> Vec<f64> {
    let window = window.max(1);
    (0..values.len())
        .map(|i| {
            let part = &values[(i + 1).saturating_sub(window)..=i];
            part.iter().sum::<f64>() / part.len() as f64
        })
        .collect()
}

/// A group's curve: at each episode the mean over its runs and the band from the least to the
/// greatest, over the episodes every run of the group reached.
#[derive(Debug, Clone, PartialEq)]
pub struct Band {
    /// The group's label (method, rules and differing settings).
    pub label: String,
    /// Runs (seeds) in the group.
    pub runs: usize,
    /// The group's colour among all groups drawn, the same in every figure: published runs take
    /// the colour of our runs of the same settings.
    pub slot: usize,
    /// The published runs (drawn dashed, over a fainter band).
    pub published: bool,
    /// The mean at episodes 1, 2, ….
    pub mean: Vec<f64>,
    /// The least.
    pub lo: Vec<f64>,
    /// The greatest.
    pub hi: Vec<f64>,
}

impl Band {
    /// The band of `series`, one per run.
    pub fn of(label: String, slot: usize, series: &[&[f64]]) -> Self {
        let len = series.iter().map(|s| s.len()).min().unwrap_or(0);
        let at = |i: usize| series.iter().map(move |s| s[i]);
        Self {
            label,
            slot,
            published: false,
            runs: series.len(),
            mean: (0..len).map(|i| at(i).sum::<f64>() / series.len() as f64).collect(),
            lo: (0..len).map(|i| at(i).fold(f64::INFINITY, f64::min)).collect(),
            hi: (0..len).map(|i| at(i).fold(f64::NEG_INFINITY, f64::max)).collect(),
        }
    }
}

/// One figure: a title, an axis label and one band per group.
#[derive(Debug, Clone)]
pub struct Figure {
    /// File name without extension.
    pub name: &'static str,
    /// Title.
    pub title: String,
    /// The y axis' label.
    pub y_label: &'static str,
    /// Whether the values are whole numbers (the y axis' labels are then written as such).
    pub integer_y: bool,
    /// The curves.
    pub bands: Vec<Band>,
}

impl Figure {
    /// The figure's size in pixels: the chart, and a legend line per curve below it.
    pub fn size(&self) -> (u32, u32) {
        (SIZE.0, SIZE.1 + LEGEND_LINE * self.bands.len() as u32 + 20)
    }
}

/// The figures of `runs`, grouped as the results table groups them; the pseudo-reward and the
/// Diverse metrics smoothed by a trailing mean of `smooth` rounds in each run first.
pub fn figures(runs: &[RunCurves], smooth: usize) -> Vec<Figure> {
    let made: Vec<(&TrainConfig, &Provenance)> = runs.iter().map(|r| (&r.cfg, &r.provenance)).collect();
    let groups = crate::results::table::groups(&made);
    let envs: std::collections::BTreeSet<&str> = groups.iter().map(|(env, _, _)| env.as_str()).collect();
    let label = |env: &str, label: &str| if envs.len() > 1 { format!("{env}: {label}") } else { label.to_string() };
    let on = envs.iter().copied().collect::<Vec<_>>().join(", ");
    let colours = colour_slots(&groups, runs);
    let band = |pick: &dyn Fn(&RunCurves) -> Option<Vec<f64>>| -> Vec<Band> {
        groups
            .iter()
            .zip(&colours)
            .filter_map(|((env, name, members), &(slot, published))| {
                let series: Vec<Vec<f64>> = members.iter().filter_map(|&i| pick(&runs[i])).collect();
                let refs: Vec<&[f64]> = series.iter().map(Vec::as_slice).collect();
                (!refs.is_empty()).then(|| Band { published, ..Band::of(label(env, name), slot, &refs) })
            })
            .collect()
    };
    let smoothed = |v: &[f64]| trailing_mean(v, smooth);
    let every = if smooth > 1 { format!(", trailing mean of {smooth} rounds") } else { String::new() };
    // Each figure is drawn when some run has its curve; a run without one (a metric its method
    // does not compute, a published run's unlogged pseudo-reward) draws none. The running log q
    // is already an exponential average: not smoothed again.
    let all = [
        (
            "skills",
            format!("Number of skills ({on})"),
            "active skills",
            true,
            band(&|r| r.cfg.finetune.is_none().then(|| r.skills.clone())),
        ),
        (
            "best_return",
            format!("Best active skill's maximum return so far ({on})"),
            "maximum environment return",
            false,
            band(&|r| Some(r.best_return.clone())),
        ),
        (
            "pseudo_reward",
            format!("DIAYN pseudo-reward ({on}{every})"),
            "mean log q(z|s') + ln n",
            false,
            band(&|r| r.pseudo_reward.as_deref().map(smoothed)),
        ),
        (
            "diverse1",
            format!("Diverse1 metric ({on}{every})"),
            "Diverse1",
            false,
            band(&|r| r.diverse1.as_deref().map(smoothed)),
        ),
        (
            "diverse2",
            format!("Diverse2 metric ({on}{every})"),
            "Diverse2",
            false,
            band(&|r| r.diverse2.as_deref().map(smoothed)),
        ),
        (
            "running_log_q",
            format!("Running log q(z|s), the paper's Figures 5 and 6 ({on})"),
            "running log q(z|s)",
            false,
            band(&|r| r.running_log_q.clone()),
        ),
        (
            "coverage",
            format!("State coverage: distinct 1 m ground cells visited so far ({on})"),
            "cells",
            true,
            band(&|r| r.coverage.clone()),
        ),
        (
            "finetune_return",
            format!("Fine-tunes' episode return ({on}{every})"),
            "environment return",
            false,
            band(&|r| r.task_return.as_deref().map(smoothed)),
        ),
    ];
    all.into_iter()
        .filter(|(_, _, _, _, bands)| !bands.is_empty())
        .map(|(name, title, y_label, integer_y, bands)| Figure { name, title, y_label, integer_y, bands })
        .collect()
}

/// A colour per curve: the methods' own, in the paper's order, then a palette.
/// Each group's colour and whether it is published runs: a published group whose label is one
/// of ours with ` [published]` added shares that group's colour, so that each method's two
/// curves read as a pair; every other group has a colour of its own.
fn colour_slots(groups: &[(String, String, Vec<usize>)], runs: &[RunCurves]) -> Vec<(usize, bool)> {
    let published =
        |members: &[usize]| members.iter().all(|&i| runs[i].provenance.program == crate::results::published::PUBLISHED);
    let key = |(env, name, members): &(String, String, Vec<usize>)| {
        let mine = if published(members) { name.strip_suffix(" [published]").unwrap_or(name) } else { name };
        (env.clone(), mine.to_string())
    };
    let mut keys: Vec<(String, String)> = Vec::new();
    groups
        .iter()
        .map(|g| {
            let k = key(g);
            let slot = keys.iter().position(|seen| *seen == k).unwrap_or_else(|| {
                keys.push(k);
                keys.len() - 1
            });
            (slot, published(&g.2))
        })
        .collect()
}

fn colour(i: usize) -> RGBColor {
    const COLOURS: [RGBColor; 12] = [
        RGBColor(31, 119, 180),
        RGBColor(255, 127, 14),
        RGBColor(44, 160, 44),
        RGBColor(214, 39, 40),
        RGBColor(148, 103, 189),
        RGBColor(140, 86, 75),
        RGBColor(227, 119, 194),
        RGBColor(23, 190, 207),
        RGBColor(188, 189, 34),
        RGBColor(127, 127, 127),
        RGBColor(0, 0, 0),
        RGBColor(174, 120, 0),
    ];
    COLOURS[i % COLOURS.len()]
}

/// Draw `fig` on `area`: the chart, and below it the legend, outside the data.
fn draw<DB: DrawingBackend>(fig: &Figure, area: &DrawingArea<DB, Shift>) -> std::result::Result<(), String> {
    let e = |err: DrawingAreaErrorKind<DB::ErrorType>| err.to_string();
    area.fill(&WHITE).map_err(e)?;
    let (chart_area, legend_area) = area.split_vertically(SIZE.1);
    let episodes = fig.bands.iter().map(|b| b.mean.len()).max().unwrap_or(1).max(2);
    let values = || fig.bands.iter().flat_map(|b| b.lo.iter().chain(&b.hi)).copied().filter(|x| x.is_finite());
    let (mut lo, mut hi) = (values().fold(f64::INFINITY, f64::min), values().fold(f64::NEG_INFINITY, f64::max));
    if !lo.is_finite() {
        (lo, hi) = (0.0, 1.0);
    }
    let pad = ((hi - lo) * 0.05).max(if fig.integer_y { 0.5 } else { 1e-6 });
    let mut chart = ChartBuilder::on(&chart_area)
        .caption(&fig.title, ("sans-serif", 26))
        .margin(16)
        .margin_right(36)
        .x_label_area_size(50)
        .y_label_area_size(80)
        .build_cartesian_2d(1f64..episodes as f64, (lo - pad)..(hi + pad))
        .map_err(e)?;
    // Episodes, and skill counts, are whole numbers: their labels are too.
    let whole = |x: &f64| format!("{x:.0}");
    let y_labels = if fig.integer_y { ((hi - lo).round() as usize + 1).clamp(2, 12) } else { 10 };
    // As many decimals as a tenth of the range needs, and one more.
    let decimals = (1.0 - ((hi - lo + 2.0 * pad) / 10.0).log10().floor()).clamp(0.0, 8.0) as usize;
    chart
        .configure_mesh()
        .x_desc("episode")
        .y_desc(fig.y_label)
        .x_label_formatter(&whole)
        .y_labels(y_labels)
        .y_label_formatter(&|y: &f64| {
            // No "-0.000": a value that rounds to zero is written as zero.
            let y = if y.abs() < 0.5 * 10f64.powi(-(decimals as i32)) { 0.0 } else { *y };
            if fig.integer_y {
                whole(&y)
            } else {
                format!("{y:.decimals$}")
            }
        })
        .label_style(("sans-serif", 16))
        .axis_desc_style(("sans-serif", 18))
        .draw()
        .map_err(e)?;
    for b in &fig.bands {
        let c = colour(b.slot);
        let x = |j: usize| (j + 1) as f64;
        let outline: Vec<(f64, f64)> =
            (0..b.hi.len()).map(|j| (x(j), b.hi[j])).chain((0..b.lo.len()).rev().map(|j| (x(j), b.lo[j]))).collect();
        if b.runs > 1 {
            let fill = if b.published { 0.08 } else { 0.18 };
            chart.draw_series(std::iter::once(Polygon::new(outline, c.mix(fill).filled()))).map_err(e)?;
        }
        let points = (0..b.mean.len()).map(|j| (x(j), b.mean[j]));
        if b.published {
            chart.draw_series(DashedLineSeries::new(points, 7, 5, c.stroke_width(2))).map_err(e)?;
        } else {
            chart.draw_series(LineSeries::new(points, c.stroke_width(2))).map_err(e)?;
        }
    }
    for (i, b) in fig.bands.iter().enumerate() {
        let c = colour(b.slot);
        let y = 4 + (i as u32 * LEGEND_LINE) as i32;
        let seeds = if b.runs == 1 { "1 run".to_string() } else { format!("{} runs, min–max", b.runs) };
        if b.published {
            for dash in [(96, 103), (108, 115), (120, 126)] {
                legend_area
                    .draw(&PathElement::new(vec![(dash.0, y + 9), (dash.1, y + 9)], c.stroke_width(3)))
                    .map_err(e)?;
            }
        } else {
            legend_area.draw(&PathElement::new(vec![(96, y + 9), (126, y + 9)], c.stroke_width(3))).map_err(e)?;
        }
        let text = format!("{} (mean of {seeds})", b.label);
        legend_area.draw(&Text::new(text, (136, y), ("sans-serif", 16).into_font().color(&BLACK))).map_err(e)?;
    }
    area.present().map_err(e)
}

/// Make `fig`'s PNG and SVG and its CSV (group, runs, episode, mean, lo, hi) in `dir`.
pub fn write(fig: &Figure, dir: &Path) -> Result<()> {
    let failed = |what: &str, why: String| Error::Config(format!("could not draw {}.{what}: {why}", fig.name));
    let size = fig.size();
    let mut pixels = vec![0u8; (size.0 * size.1 * 3) as usize];
    {
        let area = BitMapBackend::with_buffer(&mut pixels, size).into_drawing_area();
        draw(fig, &area).map_err(|why| failed("png", why))?;
    }
    write_png(&dir.join(format!("{}.png", fig.name)), &pixels, size)?;
    let mut svg = String::new();
    {
        let area = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        draw(fig, &area).map_err(|why| failed("svg", why))?;
    }
    crate::run::write_atomic(&dir.join(format!("{}.svg", fig.name)), svg.as_bytes())?;
    let mut csv = String::from("group,runs,episode,mean,lo,hi\n");
    for b in &fig.bands {
        for j in 0..b.mean.len() {
            let _ = writeln!(csv, "\"{}\",{},{},{},{},{}", b.label, b.runs, j + 1, b.mean[j], b.lo[j], b.hi[j]);
        }
    }
    crate::run::write_atomic(&dir.join(format!("{}.csv", fig.name)), csv.as_bytes())
}

/// Write RGB pixels of `size` as a PNG file.
pub fn write_png(path: &Path, rgb: &[u8], size: (u32, u32)) -> Result<()> {
    let failed = |e: png::EncodingError| Error::Config(format!("could not write {}: {e}", path.display()));
    let mut encoded = Vec::new();
    {
        let mut encoder = png::Encoder::new(&mut encoded, size.0, size.1);
        encoder.set_color(png::ColorType::Rgb);
        encoder.set_depth(png::BitDepth::Eight);
        encoder.write_header().map_err(failed)?.write_image_data(rgb).map_err(failed)?;
    }
    crate::run::write_atomic(path, &encoded)
}

/// Where a TrueType font for the figures' text is looked for.
const FONTS: &[&str] = &[
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/truetype/liberation/LiberationSans-Regular.ttf",
    "/Library/Fonts/Arial.ttf",
    "/System/Library/Fonts/Supplemental/Arial.ttf",
    "C:\\Windows\\Fonts\\arial.ttf",
];

/// Load the figures' font once: `$ITERDIAYN_FONT`, else the first of [`FONTS`] that exists.
pub fn load_font() -> Result<()> {
    static LOADED: std::sync::OnceLock<std::result::Result<(), String>> = std::sync::OnceLock::new();
    LOADED
        .get_or_init(|| {
            let chosen = std::env::var_os("ITERDIAYN_FONT").map(PathBuf::from);
            let path = chosen.clone().or_else(|| FONTS.iter().map(PathBuf::from).find(|p| p.exists())).ok_or_else(|| {
                "no TrueType font for the figures' text was found; install one (Debian: apt-get install fonts-dejavu-core) or point ITERDIAYN_FONT at a .ttf file".to_string()
            })?;
            let bytes = std::fs::read(&path).map_err(|e| format!("could not read the font {}: {e}", path.display()))?;
            let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
            plotters::style::register_font("sans-serif", FontStyle::Normal, bytes)
                .map_err(|_| format!("{} is not a TrueType or OpenType font", path.display()))
        })
        .clone()
        .map_err(Error::Config)
}

/// Draw every figure of the runs in `dirs` into `out`; the figures' names.
pub fn plot(dirs: &[PathBuf], out: &Path, smooth: usize) -> Result<Vec<&'static str>> {
    load_font()?;
    let runs: Vec<RunCurves> = dirs.iter().map(|d| read_curves(d)).collect::<Result<_>>()?;
    crate::files::create_folder(out).map_err(Error::io("create", out))?;
    let figs = figures(&runs, smooth);
    for fig in &figs {
        write(fig, out)?;
    }
    Ok(figs.iter().map(|f| f.name).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_band_is_the_mean_and_range_over_the_episodes_every_run_reached() {
        let b = Band::of("x".into(), 0, &[&[1.0, 2.0, 3.0], &[3.0, 6.0]]);
        assert_eq!((b.mean, b.lo, b.hi, b.runs), (vec![2.0, 4.0], vec![1.0, 2.0], vec![3.0, 6.0], 2));
        assert_eq!(trailing_mean(&[1.0, 3.0, 5.0, 7.0], 2), vec![1.0, 2.0, 4.0, 6.0]);
    }

    /// Published runs share the colour of our runs of the same label, and only they are drawn
    /// as published; groups without a partner get colours of their own.
    #[test]
    fn the_published_runs_take_the_colour_of_ours_with_the_same_settings() {
        let run = |program: &str| RunCurves {
            dir: PathBuf::new(),
            cfg: TrainConfig::default(),
            provenance: Provenance { program: program.into(), ..Provenance::default() },
            skills: Vec::new(),
            best_return: Vec::new(),
            pseudo_reward: None,
            diverse1: None,
            diverse2: None,
            running_log_q: None,
            task_return: None,
            coverage: None,
        };
        let runs = [run("iterdiayn-gpu 0.1.0"), run(crate::results::published::PUBLISHED), run("iterdiayn-gpu 0.1.0")];
        let group = |name: &str, members: Vec<usize>| ("hopper".to_string(), name.to_string(), members);
        let groups = [
            group("naive (reference)", vec![0]),
            group("naive (reference) [published]", vec![1]),
            group("baseline (reference)", vec![2]),
            group("diverse2 (reference) [published]", vec![1]),
        ];
        assert_eq!(colour_slots(&groups, &runs), vec![(0, false), (0, true), (1, false), (2, true)]);
    }
}
