//! Fine-tunes: a skill of a run trained further on the environment's reward. Its first action is
//! the source skill's; from scratch differs from it only in the starting weights; `--skill best`
//! takes the best score it records; it learns from the environment's reward; it resumes byte for
//! byte; bad sources get one sentence.

use std::path::{Path, PathBuf};

use iterdiayn_gpu::algo::{Agent, Batch};
use iterdiayn_gpu::backend::prelude::*;
use iterdiayn_gpu::backend::CpuBackend;
use iterdiayn_gpu::config::{Critics, FineTune, TrainConfig};
use iterdiayn_gpu::run::checkpoint;
use iterdiayn_gpu::train::Trainer;

use crate::common::{assert_same_files, ok, read, run, tiny};

/// A tiny skill discovery run (3 skills of 5) to fine-tune, trained once for this file.
fn source() -> &'static Path {
    static RUN: std::sync::OnceLock<tempfile::TempDir> = std::sync::OnceLock::new();
    RUN.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        ok(&tiny(&dir.path().join("run"), &["--device", "cpu"]));
        dir
    })
    .path()
    .join("run")
    .leak()
}

/// The source's settings set up as a fine-tune of `skill` (as `finetune` sets them), `runs` side
/// by side.
fn finetune_config(skill: usize, critics: Critics, from_scratch: bool, runs: usize) -> TrainConfig {
    let mut cfg = TrainConfig::load(&source().join("config.toml")).unwrap();
    cfg.method = iterdiayn_gpu::config::Method::Baseline;
    cfg.runs = runs;
    cfg.out = None;
    cfg.finetune = Some(FineTune {
        source: source().to_path_buf(),
        source_method: iterdiayn_gpu::config::Method::Baseline,
        skill,
        critics,
        source_alpha: !from_scratch,
        from_scratch,
        select_episodes: 0,
        actor_delay: 0,
        selection: Vec::new(),
    });
    cfg
}

fn params<B: Backend>(be: &B, nets: &[&[B::Tensor]]) -> Vec<Vec<f32>> {
    nets.iter().flat_map(|n| n.iter().map(|t| be.download(t))).collect()
}

#[test]
fn the_first_action_is_the_source_skills_action() {
    let be = CpuBackend::<f32>::new();
    let (src, _) = checkpoint::load(&be, source()).unwrap();
    let od = src.cfg.obs_dim;
    let obs: Vec<f32> = (0..4 * od).map(|i| (i as f32 * 0.37).sin()).collect();
    let mean = |agent: &Agent<CpuBackend<f32>>, runs: usize, skill: usize| {
        let o = be.upload(&obs.repeat(runs), [runs, 4, od]);
        be.download(&agent.act_mean(&be, &o, &be.upload(&vec![skill as f32; 4 * runs], [runs, 4, 1])))
    };
    for (skill, runs) in [(2, 1), (1, 2)] {
        let t = Trainer::new(&finetune_config(skill, Critics::Fresh, false, runs), be).unwrap();
        let want = mean(&src, 1, skill);
        assert_eq!(mean(&t.agent, runs, skill), want.repeat(runs), "skill {skill}, {runs} runs side by side");
        let scratch = Trainer::new(&finetune_config(skill, Critics::Fresh, true, runs), be).unwrap();
        assert_ne!(mean(&scratch.agent, runs, skill), want.repeat(runs), "from scratch starts elsewhere");
    }
}

#[test]
fn from_scratch_differs_from_a_finetune_only_in_its_starting_weights() {
    let be = CpuBackend::<f32>::new();
    let (src, _) = checkpoint::load(&be, source()).unwrap();
    let tuned = Trainer::new(&finetune_config(1, Critics::Fresh, false, 1), be).unwrap();
    let scratch = Trainer::new(&finetune_config(1, Critics::Fresh, true, 1), be).unwrap();
    let pretrained = Trainer::new(&finetune_config(1, Critics::Pretrained, false, 1), be).unwrap();
    let (a, s, p) = (&tuned.agent, &scratch.agent, &pretrained.agent);
    // The actor is the source's; fresh critics and the discriminator are those of the same seed
    // from scratch; pretrained critics are the source's.
    assert_eq!(params(&be, &[&a.actor.params]), params(&be, &[&src.actor.params]));
    assert_ne!(params(&be, &[&s.actor.params]), params(&be, &[&src.actor.params]));
    assert_eq!(params(&be, &[&a.critic.params, &a.disc.params]), params(&be, &[&s.critic.params, &s.disc.params]));
    assert_eq!(params(&be, &[&p.critic.params]), params(&be, &[&src.critic.params]));
    assert_eq!(be.download(&a.log_alpha), be.download(&src.log_alpha));
    // Everything else is the same: the settings but for the starting weights.
    let (ft, sc) = (tuned.cfg.finetune.as_ref().unwrap(), scratch.cfg.finetune.as_ref().unwrap());
    assert_eq!(
        TrainConfig { finetune: None, ..tuned.cfg.clone() },
        TrainConfig { finetune: None, ..scratch.cfg.clone() }
    );
    assert_eq!((ft.skill, ft.critics, ft.source.clone()), (sc.skill, sc.critics, sc.source.clone()));
}

/// A batch of skill 0's transitions with the environment's `reward`, one row each.
fn task_batch(
    be: &CpuBackend<f32>,
    cfg: &iterdiayn_gpu::algo::AgentConfig,
    reward: &[f32],
) -> Batch<<CpuBackend<f32> as MemoryOps>::Tensor> {
    let (od, ad, rows) = (cfg.obs_dim, cfg.act_dim, reward.len());
    let up = |w: usize, f: &dyn Fn(usize) -> f32| be.upload(&(0..rows * w).map(f).collect::<Vec<_>>(), [1, rows, w]);
    Batch {
        obs: up(od, &|i| (i as f32).sin()),
        action: up(ad, &|i| (i as f32 * 0.3).cos() * 0.5),
        next_obs: up(od, &|i| (i as f32 + 1.0).sin()),
        skill: up(1, &|_| 0.0),
        done: up(1, &|_| 0.0),
        reward: Some(be.upload(reward, [1, rows, 1])),
    }
}

#[test]
fn a_finetune_learns_from_the_environments_reward() {
    let be = CpuBackend::<f32>::new();
    let mut t = Trainer::new(&finetune_config(0, Critics::Fresh, false, 1), be).unwrap();
    let disc = params(&be, &[&t.agent.disc.params]);
    let reward: Vec<f32> = (0..8).map(|i| i as f32 - 2.5).collect();
    let batch = task_batch(&be, &t.agent.cfg, &reward);
    let rows = reward.len();
    let skills = iterdiayn_gpu::algo::Skills::new(&be, vec![t.runs[0].skill_count()]);
    let stats = t.agent.update(&be, &batch, &skills);
    let mean = reward.iter().sum::<f32>() / rows as f32;
    assert!((be.download(&stats.reward_mean)[0] - mean).abs() < 1e-6, "the critics' reward is the batch's");
    assert_eq!(params(&be, &[&t.agent.disc.params]), disc, "the discriminator is left as it is");
}

#[test]
fn a_finetunes_return_after_part_of_its_budget_is_the_mean_of_the_tenth_before() {
    use iterdiayn_gpu::results::table::return_at;
    let returns: Vec<f64> = (1..=40).map(f64::from).collect();
    // 40 rounds: a tenth is 4, so 10 % is the mean of rounds 1–4, 50 % of 17–20, 100 % of 37–40.
    assert_eq!(return_at(&returns, 40, 0.1), Some(2.5));
    assert_eq!(return_at(&returns, 40, 0.5), Some(18.5));
    assert_eq!(return_at(&returns, 40, 1.0), Some(38.5));
    // A run stopped at round 30 of 40 has no return at 100 % yet.
    assert_eq!(return_at(&returns[..30], 40, 1.0), None);
    assert_eq!(return_at(&returns[..1], 5, 0.1), Some(1.0));
}

#[test]
fn with_an_actor_delay_only_the_critics_learn_at_first() {
    let be = CpuBackend::<f32>::new();
    let mut cfg = finetune_config(0, Critics::Fresh, false, 1);
    cfg.auto_alpha = true;
    cfg.finetune.as_mut().unwrap().actor_delay = 3;
    let mut t = Trainer::new(&cfg, be).unwrap();
    let batch = task_batch(&be, &t.agent.cfg, &(0..8).map(|i| i as f32).collect::<Vec<_>>());
    let skills = iterdiayn_gpu::algo::Skills::new(&be, vec![t.runs[0].skill_count()]);
    let held = |t: &Trainer<CpuBackend<f32>>| (params(&be, &[&t.agent.actor.params]), be.download(&t.agent.log_alpha));
    let start = held(&t);
    for _ in 0..3 {
        let critic = params(&be, &[&t.agent.critic.params]);
        t.agent.update(&be, &batch, &skills);
        assert_ne!(params(&be, &[&t.agent.critic.params]), critic, "the critics learn");
        assert_eq!(held(&t), start, "the actor and α are held");
    }
    t.agent.update(&be, &batch, &skills);
    let (actor, alpha) = held(&t);
    assert!(actor != start.0 && alpha != start.1, "after the delay the actor and α learn");
}

fn finetune(args: &[&str]) -> std::process::Output {
    let mut all = vec!["finetune", source().to_str().unwrap()];
    all.extend_from_slice(args);
    all.extend_from_slice(&["--device", "cpu", "--env-threads", "1"]);
    run(&all)
}

#[test]
fn skill_best_takes_the_best_recorded_score_and_the_run_records_its_source() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("ft");
    ok(&finetune(&["--skill", "best", "--select-episodes", "2", "--episodes", "3", "--out", out.to_str().unwrap()]));
    let cfg = TrainConfig::load(&out.join("config.toml")).unwrap();
    let ft = cfg.finetune.expect("the fine-tune is recorded");
    assert_eq!(ft.selection.len(), 3, "a score for each active skill");
    let best = (0..3).fold(0, |b, k| if ft.selection[k] > ft.selection[b] { k } else { b });
    assert_eq!(ft.skill, best, "scores {:?}", ft.selection);
    assert_eq!((ft.select_episodes, ft.from_scratch, ft.source_alpha), (2, false, true));
    assert_eq!(ft.source, std::fs::canonicalize(source()).unwrap());
    // Every round plays the chosen skill.
    let rows = crate::common::csv_rows(out.join("metrics.csv"));
    assert!(rows.len() >= 3 && rows.iter().all(|r| r[2] == best.to_string()), "{rows:?}");
    // A given --alpha is the run's, not the source's.
    let set = dir.path().join("set");
    ok(&finetune(&["--skill", "0", "--alpha", "0.05", "--episodes", "3", "--out", set.to_str().unwrap()]));
    let ft = TrainConfig::load(&set.join("config.toml")).unwrap().finetune.unwrap();
    assert_eq!((ft.skill, ft.source_alpha, ft.select_episodes), (0, false, 0));
    // The table gives fine-tunes their own rows, apart from the skill discovery run's.
    let table = run(&["table", source().to_str().unwrap(), out.to_str().unwrap(), set.to_str().unwrap()]);
    ok(&table);
    let text = String::from_utf8_lossy(&table.stdout);
    let tuned_row = text.lines().find(|l| l.contains("finetune best skill of baseline (critics fresh)")).expect(&text);
    assert!(text.contains("finetune skill 0 of baseline (critics fresh)"), "{text}");
    // Three rounds: the tenth of the budget is one round, so the last point is the last round's.
    let last = crate::common::csv_rows(out.join("metrics.csv")).last().unwrap()[4].parse::<f64>().unwrap();
    assert!(tuned_row.trim_end_matches(" |").ends_with(&format!("{last:.2}")), "{tuned_row} against {last}");
    // The figures draw the fine-tunes by their return, and none of the skill metrics their
    // discriminator no longer learns.
    let figures = dir.path().join("figures");
    ok(&run(&["plot", out.to_str().unwrap(), set.to_str().unwrap(), "--out", figures.to_str().unwrap()]));
    let curves = read(figures.join("finetune_return.csv"));
    assert!(curves.lines().count() > 3 && curves.contains("finetune best skill of baseline"), "{curves}");
    for absent in ["pseudo_reward.csv", "diverse1.csv", "skills.csv"] {
        assert!(!figures.join(absent).exists(), "{absent} drawn for fine-tunes");
    }
}

#[test]
fn a_finetune_resumes_byte_for_byte() {
    let dir = tempfile::tempdir().unwrap();
    let (straight, stopped) = (dir.path().join("straight"), dir.path().join("stopped"));
    let common = ["--skill", "1", "--critics", "pretrained", "--checkpoint-every", "2", "--no-tensorboard"];
    let go = |out: &PathBuf, episodes: &str| {
        let mut args = common.to_vec();
        args.extend_from_slice(&["--episodes", episodes, "--out", out.to_str().unwrap()]);
        ok(&finetune(&args));
    };
    go(&straight, "8");
    go(&stopped, "4");
    ok(&run(&["train", "--resume", stopped.to_str().unwrap(), "--episodes", "8"]));
    let files = ["metrics.csv", "schedule.csv", "checkpoint.safetensors", "checkpoint.json", "replay.bin"];
    assert_same_files(&straight, &stopped, &files, "a fine-tune resumed");
    assert!(read(stopped.join("config.toml")).contains("[finetune]"));
}

#[test]
fn bad_sources_and_skills_get_one_sentence() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("x");
    let o = out.to_str().unwrap();
    let refused = |args: &[&str], needle: &str| {
        let got = finetune(args);
        let err = String::from_utf8_lossy(&got.stderr);
        assert!(!got.status.success() && !err.contains("panicked") && err.contains(needle), "{args:?}: {err}");
    };
    refused(&["--skill", "3", "--out", o], "--skill 3 is not a skill of the run in");
    refused(&["--skill", "three", "--out", o], "neither a skill number nor 'best'");
    refused(
        &["--skill", "0", "--env", "bipedal-walker", "--out", o],
        "a fine-tune trains on its source run's environment",
    );
    refused(&["--skill", "0", "--env", "pendulum", "--out", o], "unknown environment 'pendulum'");
    refused(&["--skill", "0", "--hidden", "8", "--out", o], "--hidden cannot change");
    // A fine-tune trains one skill with its source's skills and no schedule: a method, a skill
    // count or a schedule's rule would be overruled without a word.
    for flag in [&["--method", "diverse1"][..], &["--skills", "2"], &["--interval", "5"], &["--min-rounds-mult", "2"]] {
        let name = flag[0];
        refused(&[&["--skill", "0", "--out", o][..], flag].concat(), &format!("{name} has no say in a fine-tune"));
    }
    refused(&["--skill", "best", "--select-episodes", "0", "--out", o], "--select-episodes must be at least 1");
    // From scratch, no weight comes from the source: its critics cannot be asked for too.
    refused(&["--skill", "0", "--from-scratch", "--critics", "pretrained", "--out", o], "give one of the two");
    // An actor delay past every update the budget allows ((4 episodes + 3 copies) × 25 steps ×
    // 1 update a step) would leave the skill as it was.
    refused(
        &["--skill", "0", "--episodes", "4", "--actor-delay", "175", "--out", o],
        "--actor-delay 175 is at least the 175 gradient updates that 4 episodes of at most 25 steps allow",
    );
    // A bad count is refused before any skill is played to choose the best.
    let early = finetune(&["--skill", "best", "--envs", "0", "--out", o]);
    let err = String::from_utf8_lossy(&early.stderr);
    assert!(err.contains("--envs must be at least 1") && !err.contains("choosing the skill"), "{err}");
    // A folder with a config but no checkpoint, a folder that is no run, nothing, and a run's
    // file where its folder is asked for.
    let empty = dir.path().join("empty");
    std::fs::create_dir(&empty).unwrap();
    std::fs::copy(source().join("config.toml"), empty.join("config.toml")).unwrap();
    let file = source().join("config.toml");
    let in_file = format!("is a file: a run is named by its folder (here {})", source().display());
    for (folder, needle) in [
        (&empty, "holds no checkpoint"),
        (&dir.path().to_path_buf(), "is not a run folder: it has no config.toml"),
        (&out, "there is no run folder at"),
        (&file, in_file.as_str()),
    ] {
        let got = run(&["finetune", folder.to_str().unwrap(), "--skill", "0", "--out", o]);
        let err = String::from_utf8_lossy(&got.stderr);
        assert!(!got.status.success() && err.contains(needle), "{err}");
    }
    assert!(!out.exists(), "a refused fine-tune made its folder");
}

/// A fine-tune's config.toml edited by hand to say what no fine-tune does (a skill past its
/// source's, a schedule, the source's critics from scratch, an actor that never learns) gets one
/// sentence from `train --config`, before any folder is made.
#[test]
fn an_edited_finetune_config_is_refused_in_one_sentence() {
    let dir = tempfile::tempdir().unwrap();
    for (edit, says) in [
        (
            &(|c: &mut TrainConfig| c.finetune.as_mut().unwrap().skill = 9) as &dyn Fn(&mut TrainConfig),
            "skill 9 is not one of its 3 skills",
        ),
        (&|c: &mut TrainConfig| c.method = iterdiayn_gpu::config::Method::Diverse1, "not method diverse1"),
        (
            &|c: &mut TrainConfig| {
                let ft = c.finetune.as_mut().unwrap();
                (ft.from_scratch, ft.critics) = (true, Critics::Pretrained);
            },
            "give one of the two",
        ),
        (
            &|c: &mut TrainConfig| c.finetune.as_mut().unwrap().actor_delay = 1 << 40,
            "the skill's actor would never learn",
        ),
        // Within the config's own skills, but never trained by the source (3 active of 5).
        (
            &|c: &mut TrainConfig| {
                c.skills = 5;
                c.finetune.as_mut().unwrap().skill = 4;
            },
            "[finetune] skill 4 is not a skill of the run in",
        ),
    ] {
        let mut cfg = finetune_config(0, Critics::Fresh, false, 1);
        edit(&mut cfg);
        let path = dir.path().join("config.toml");
        std::fs::write(&path, cfg.to_toml()).unwrap();
        let out = dir.path().join("out");
        let o = run(&["train", "--config", path.to_str().unwrap(), "--out", out.to_str().unwrap()]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(o.status.code() == Some(1) && err.contains(says) && !err.contains("panicked"), "{err}");
        assert!(!out.exists(), "a refused config made its run folder");
    }
}

#[test]
fn a_grid_finetunes_every_run_of_a_grid_as_each_would_alone() {
    let dir = tempfile::tempdir().unwrap();
    let (src, ft) = (dir.path().join("src"), dir.path().join("ft"));
    let small = [
        "--env",
        "mountain-car",
        "--envs",
        "2",
        "--max-episode-steps",
        "30",
        "--hidden",
        "16",
        "--batch",
        "16",
        "--max-skills",
        "4",
        "--device",
        "cpu",
        "--env-threads",
        "1",
        "--no-tensorboard",
    ];
    let grid = |extra: &[&str]| run(&[&["grid"][..], &small, extra].concat());
    let sources = ["--methods", "baseline", "--skills", "3", "--seeds", "0,1", "--episodes", "4"];
    ok(&grid(&[&sources[..], &["--out", src.to_str().unwrap()]].concat()));
    // Both sources' fine-tunes side by side in one pass, each from its own source.
    let s = src.to_str().unwrap();
    ok(&grid(&[
        "--finetune",
        s,
        "--skill",
        "1",
        "--seeds",
        "5",
        "--episodes",
        "3",
        "--runs-per-pass",
        "2",
        "--out",
        ft.to_str().unwrap(),
    ]));
    let names = ["baseline__seed-0__finetune__seed-5", "baseline__seed-1__finetune__seed-5"];
    for (k, name) in names.iter().enumerate() {
        let cfg = TrainConfig::load(&ft.join(name).join("config.toml")).unwrap();
        let tune = cfg.finetune.expect("a fine-tune");
        let source = src.join(format!("baseline__seed-{k}"));
        assert_eq!((cfg.seed, cfg.episodes, tune.skill), (5, 3, 1));
        assert_eq!(tune.source, std::fs::canonicalize(&source).unwrap());
        // The run its source and seed give alone.
        let alone = dir.path().join(format!("alone-{k}"));
        let args = [
            "finetune",
            source.to_str().unwrap(),
            "--skill",
            "1",
            "--seed",
            "5",
            "--episodes",
            "3",
            "--out",
            alone.to_str().unwrap(),
        ];
        ok(&run(&[&args[..], &["--device", "cpu", "--env-threads", "1", "--no-tensorboard"]].concat()));
        assert_same_files(&ft.join(name), &alone, &["metrics.csv", "checkpoint.safetensors"], "a fine-tune of a grid");
    }
    // The fine-tune's flags belong with --finetune, and the skill counts and schedule with the
    // sources: a fine-tune sets them itself.
    let o = grid(&["--skill", "0", "--out", dir.path().join("x").to_str().unwrap()]);
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("give it with --finetune GRID"));
    let o = grid(&["--finetune", s, "--skill", "1", "--skills", "3", "--out", dir.path().join("y").to_str().unwrap()]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("--skills has no say in a fine-tune"), "{err}");
    assert!(!dir.path().join("y").exists(), "a refused grid made its folder");
}
