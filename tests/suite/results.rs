//! What a researcher looks at: TensorBoard's own reader sees every scalar of a run under
//! CleanRL's tags, each round's return at its step, and a resumed run's steps once; the figures
//! plot exactly the numbers of the runs they are drawn from.

use std::path::Path;
use std::process::Command;

use iterdiayn_gpu::config::{Method, TrainConfig};
use serde_json::Value;

use crate::common::{csv_rows, ok, read, run, tiny};

/// The scalars of `dir` as TensorBoard reads them: tag → [(step, value)].
fn tensorboard(dir: &Path) -> serde_json::Map<String, Value> {
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/scripts/read_tensorboard.py");
    let o = Command::new("python3").arg(script).arg(dir).output().expect("python3 runs");
    assert!(
        o.status.success(),
        "TensorBoard's reader failed (scripts/test.sh installs it): {}",
        String::from_utf8_lossy(&o.stderr)
    );
    match serde_json::from_slice(&o.stdout).expect("the reader prints JSON") {
        Value::Object(m) => m,
        other => panic!("not a table of tags: {other}"),
    }
}

fn points(tags: &serde_json::Map<String, Value>, tag: &str) -> Vec<(u64, f64)> {
    let list = tags.get(tag).unwrap_or_else(|| panic!("no {tag} among {:?}", tags.keys().collect::<Vec<_>>()));
    list.as_array().unwrap().iter().map(|p| (p[0].as_u64().unwrap(), p[1].as_f64().unwrap())).collect()
}

#[test]
fn tensorboard_reads_every_round_and_the_losses_under_cleanrls_tags() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    ok(&tiny(&out, &["--log-every", "20"]));
    let tags = tensorboard(&out);
    for tag in ["losses/qf_loss", "losses/actor_loss", "losses/discriminator_loss", "losses/alpha", "charts/SPS"] {
        assert!(!points(&tags, tag).is_empty(), "{tag}");
    }
    // Each round's return at its environment step, as metrics.csv has them (in f32).
    let rows = csv_rows(out.join("metrics.csv"));
    let want: Vec<(u64, f64)> =
        rows.iter().map(|r| (r[11].parse().unwrap(), r[4].parse::<f64>().unwrap() as f32 as f64)).collect();
    assert_eq!(points(&tags, "charts/episodic_return"), want);
    assert_eq!(points(&tags, "rounds/log_q").len(), rows.len());
    // Off when asked.
    let quiet = dir.path().join("quiet");
    ok(&tiny(&quiet, &["--no-tensorboard"]));
    assert!(std::fs::read_dir(&quiet).unwrap().all(|e| !e.unwrap().file_name().to_string_lossy().contains("tfevents")));
}

#[test]
fn a_resumed_run_shows_each_step_once_in_tensorboard() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    // Stopped at its end and trained further: the second event file starts where the checkpoint was.
    ok(&tiny(&out, &["--episodes", "6", "--checkpoint-every", "2"]));
    ok(&crate::common::run(&["train", "--resume", out.to_str().unwrap(), "--episodes", "12"]));
    let files = std::fs::read_dir(&out)
        .unwrap()
        .filter(|e| e.as_ref().unwrap().file_name().to_string_lossy().contains("tfevents"))
        .count();
    assert_eq!(files, 2);
    let returns = points(&tensorboard(&out), "charts/episodic_return");
    let steps: Vec<u64> = returns.iter().map(|p| p.0).collect();
    let rows = csv_rows(out.join("metrics.csv"));
    assert_eq!(rows.len(), 12);
    let want: Vec<u64> = rows.iter().map(|r| r[11].parse().unwrap()).collect();
    assert_eq!(steps, want);
}

/// A run folder of `method` on mountain-car with up to 3 skills and these metrics rows (n,
/// log q, Diverse1, Diverse2, each skill's best return so far, "" for none yet).
fn hand_made_run(dir: &Path, method: Method, seed: u64, rows: &[(usize, f64, f64, f64, [&str; 3])]) {
    std::fs::create_dir_all(dir).unwrap();
    let cfg = TrainConfig {
        env: iterdiayn_envs::EnvId::MountainCar,
        method,
        seed,
        max_skills: 3,
        skills: 3,
        episodes: 3,
        ..TrainConfig::default()
    }
    .to_toml();
    std::fs::write(dir.join("config.toml"), cfg).unwrap();
    let mut csv = String::from(
        "episode,copy,skill,n_skills,env_return,length,log_q,disc_accuracy,diverse1,diverse2,env_steps,max_return_0,max_return_1,max_return_2\n",
    );
    for (i, (n, log_q, d1, d2, best)) in rows.iter().enumerate() {
        csv += &format!("{},0,0,{n},1.0,10,{log_q},0.5,{d1},{d2},{},{}\n", i + 1, 10 * (i + 1), best.join(","));
    }
    std::fs::write(dir.join("metrics.csv"), csv).unwrap();
}

/// A figure's CSV: group → [(episode, mean, lo, hi)].
fn figure(dir: &Path, name: &str) -> Vec<(String, usize, f64, f64, f64)> {
    csv_rows(dir.join(format!("{name}.csv")))
        .iter()
        .map(|r| {
            (
                r[0].trim_matches('"').to_string(),
                r[2].parse().unwrap(),
                r[3].parse().unwrap(),
                r[4].parse().unwrap(),
                r[5].parse().unwrap(),
            )
        })
        .collect()
}

#[test]
fn the_figures_plot_the_runs_numbers_with_their_spread() {
    let tmp = tempfile::tempdir().unwrap();
    let (a, b, c) = (tmp.path().join("a"), tmp.path().join("b"), tmp.path().join("c"));
    hand_made_run(
        &a,
        Method::Naive,
        0,
        &[
            (2, -1.0, 0.5, 0.0, ["10", "", ""]),
            (2, -0.5, 1.0, 0.0, ["10", "20", ""]),
            (3, -0.2, 2.0, 0.0, ["10", "20", "5"]),
        ],
    );
    // Its third skill has no return yet when it becomes active.
    hand_made_run(&b, Method::Naive, 1, &[(2, -2.0, 1.5, 0.0, ["4", "", ""]), (3, -1.0, 0.0, 0.0, ["4", "30", ""])]);
    hand_made_run(
        &c,
        Method::Diverse2,
        0,
        &[(2, -1.0, 0.0, 0.25, ["1", "", ""]), (2, -1.0, 0.0, 0.75, ["1", "2", ""])],
    );
    let out = tmp.path().join("figs");
    let paths: Vec<&str> = [&a, &b, &c].iter().map(|p| p.to_str().unwrap()).collect();
    ok(&run(&[&["plot"], &paths[..], &["--out", out.to_str().unwrap(), "--smooth", "2"]].concat()));
    // Over the episodes both naive runs reached: the mean, the least and the greatest.
    let naive = |name: &str| {
        figure(&out, name).into_iter().filter(|r| r.0 == "naive").map(|r| (r.1, r.2, r.3, r.4)).collect::<Vec<_>>()
    };
    assert_eq!(naive("skills"), [(1, 2.0, 2.0, 2.0), (2, 2.5, 2.0, 3.0)]);
    assert_eq!(naive("best_return"), [(1, 7.0, 4.0, 10.0), (2, 25.0, 20.0, 30.0)]);
    // Smoothed by a trailing mean of two rounds in each run: a [0.5, 0.75], b [1.5, 0.75].
    assert_eq!(naive("diverse1"), [(1, 1.0, 0.5, 1.5), (2, 0.75, 0.75, 0.75)]);
    let ln2 = 2f64.ln();
    let pr = naive("pseudo_reward");
    assert!((pr[0].1 - (-1.5 + ln2)).abs() < 1e-12 && (pr[0].2 - (-2.0 + ln2)).abs() < 1e-12, "{pr:?}");
    // Diverse2 only for the run that computes it.
    let d2 = figure(&out, "diverse2");
    assert_eq!(
        d2.iter().map(|r| (r.0.as_str(), r.1, r.2)).collect::<Vec<_>>(),
        [("diverse2", 1, 0.25), ("diverse2", 2, 0.5)]
    );
    for name in ["skills", "best_return", "pseudo_reward", "diverse1", "diverse2"] {
        let decoder =
            png::Decoder::new(std::io::BufReader::new(std::fs::File::open(out.join(format!("{name}.png"))).unwrap()));
        let info = decoder.read_info().unwrap().info().clone();
        // The chart, and under it, outside the data, a legend line per curve.
        let curves = figure(&out, name).iter().map(|r| r.0.clone()).collect::<std::collections::BTreeSet<_>>().len();
        let (w, h) = iterdiayn_gpu::results::plot::SIZE;
        assert_eq!(
            (info.width, info.height),
            (w, h + iterdiayn_gpu::results::plot::LEGEND_LINE * curves as u32 + 20),
            "{name}.png"
        );
        let svg = read(out.join(format!("{name}.svg")));
        let legend = if name == "diverse2" { "diverse2 (mean of 1 run)" } else { "naive (mean of 2 runs, min–max)" };
        assert!(svg.starts_with("<svg") && svg.contains(legend), "{name}.svg has no legend {legend}");
    }
    // Skill counts are whole numbers, and so are their axis labels; episodes too.
    let skills_svg = read(out.join("skills.svg"));
    assert!(!skills_svg.contains(">2.0<") && !skills_svg.contains(">1.0<"), "integer axes as integers");
    // A run folder that is not one is named.
    let bad = run(&["plot", tmp.path().to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(!bad.status.success() && String::from_utf8_lossy(&bad.stderr).contains("config.toml"));
}

/// A reference run's `plot` draws its running log q as `metrics.csv` has it, round by round; a
/// paper run has no such figure.
#[test]
fn the_running_log_q_of_a_reference_run_is_plotted_as_recorded() {
    let tmp = tempfile::tempdir().unwrap();
    let (reference, paper) = (tmp.path().join("reference"), tmp.path().join("paper"));
    ok(&tiny(&reference, &["--rules", "reference", "--method", "naive"]));
    ok(&tiny(&paper, &["--method", "naive"]));
    let recorded: Vec<f64> = csv_rows(reference.join("metrics.csv")).iter().map(|r| r[10].parse().unwrap()).collect();
    assert_eq!(recorded.len(), 6);
    for (dirs, figures) in [(vec![&reference], true), (vec![&paper], false)] {
        let out = tmp.path().join(format!("figs-{figures}"));
        let paths: Vec<&str> = dirs.iter().map(|p| p.to_str().unwrap()).collect();
        ok(&run(&[&["plot"], &paths[..], &["--out", out.to_str().unwrap()]].concat()));
        assert_eq!(out.join("running_log_q.png").exists(), figures);
        if figures {
            let plotted: Vec<f64> = figure(&out, "running_log_q").iter().map(|r| r.2).collect();
            assert_eq!(plotted, recorded);
            // The paper's Figures 5 and 6 plot the running log q without + ln n: the figure named
            // as theirs is this one, not the pseudo-reward's.
            assert!(
                read(out.join("running_log_q.svg")).contains("the paper&apos;s Figures 5 and 6")
                    || read(out.join("running_log_q.svg")).contains("the paper's Figures 5 and 6")
            );
            assert!(!read(out.join("pseudo_reward.svg")).contains("Figures 5"));
        }
    }
}

#[test]
fn a_python_reader_of_the_checkpoint_computes_our_mean_action() {
    use iterdiayn_gpu::backend::prelude::*;
    use iterdiayn_gpu::backend::CpuBackend;
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("run");
    ok(&tiny(&dir, &[]));
    let be = CpuBackend::<f32>::new();
    let (agent, _) = iterdiayn_gpu::run::checkpoint::load(&be, &dir).unwrap();
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/scripts/load_actor.py");
    for (skill, obs) in [(0usize, [-0.5f32, 0.01]), (2, [0.3, -0.04])] {
        let z = be.upload(&[skill as f32], [1, 1, 1]);
        let ours = be.download(&agent.act_mean(&be, &be.upload(&obs, [1, 1, 2]), &z));
        let o = Command::new("python3")
            .args([
                script,
                dir.to_str().unwrap(),
                "--skill",
                &skill.to_string(),
                &format!("--obs={},{}", obs[0], obs[1]),
            ])
            .output()
            .expect("python3 runs");
        assert!(
            o.status.success(),
            "the reader failed (scripts/test.sh installs safetensors): {}",
            String::from_utf8_lossy(&o.stderr)
        );
        let theirs: Vec<f64> = serde_json::from_slice(&o.stdout).unwrap();
        assert_eq!(theirs.len(), ours.len());
        for (a, b) in theirs.iter().zip(&ours) {
            assert!((a - *b as f64).abs() <= 1e-5, "skill {skill}: python {a} against ours {b}");
        }
    }
    // The layout is in the file, for readers that never saw this repository.
    let bytes = std::fs::read(dir.join("checkpoint.safetensors")).unwrap();
    let (_, meta) = safetensors::SafeTensors::read_metadata(&bytes).unwrap();
    let state: serde_json::Value = serde_json::from_str(&meta.metadata().as_ref().unwrap()["state"]).unwrap();
    assert_eq!(state["layout"], iterdiayn_gpu::run::checkpoint::LAYOUT);
    assert!(
        meta.tensors().contains_key("actor.layers.2.bias")
            && meta.tensors().contains_key("critic.layers.0.weight.adam_v")
    );
}

#[test]
fn the_report_page_holds_the_table_the_figures_every_skills_video_and_the_settings() {
    let tmp = tempfile::tempdir().unwrap();
    let grid = tmp.path().join("grid");
    ok(&run(&crate::grid::grid_args(
        &grid,
        &["--methods", "naive", "--sweep", "threshold=0.5", "--runs-per-pass", "2"],
    )));
    let out = tmp.path().join("report");
    ok(&run(&["report", grid.to_str().unwrap(), "--out", out.to_str().unwrap(), "--max-episode-steps", "30"]));
    let page = read(out.join("index.html"));
    assert!(page.contains("<td>naive</td>") && page.contains("<th>top1</th>"), "no results table");
    // Every image the page names is there, and there is one per figure and per skill.
    let images: Vec<&str> = page.split("src=\"").skip(1).map(|s| &s[..s.find('"').unwrap()]).collect();
    for image in &images {
        assert!(out.join(image).is_file(), "the page names {image}, which is not there");
    }
    let figures = images.iter().filter(|i| i.starts_with("figures/")).count();
    let gifs = images.iter().filter(|i| i.ends_with(".gif")).count();
    let sheets = images.iter().filter(|i| i.ends_with("contact-sheet.png")).count();
    // Skills, best return, pseudo-reward, Diverse1 and coverage.
    assert_eq!((figures, sheets), (5, 2), "{images:?}");
    // Two naive runs that each ended with some skills: a video of each.
    let skills: usize =
        crate::grid::run_dirs(&grid).iter().map(|d| iterdiayn_gpu::results::table::read_run(d).unwrap().n_skills).sum();
    assert_eq!(gifs, skills);
    assert!(page.contains("env = &quot;mountain-car&quot;"), "no settings");
    // A second report into the same folder is refused.
    let again = run(&["report", grid.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(!again.status.success() && String::from_utf8_lossy(&again.stderr).contains("already holds a report"));
}
