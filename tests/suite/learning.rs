//! Learning: DIAYN on MountainCarContinuous with 4 skills learns skills its discriminator can
//! tell apart on fresh rollouts, and the skills visit measurably different states.

use iterdiayn_gpu::backend::CpuBackend;
use iterdiayn_gpu::config::TrainConfig;
use iterdiayn_gpu::results::eval::{evaluate, Policy};
use iterdiayn_gpu::train::Trainer;

/// Chance is 1/4 for four skills; the trained discriminator must do at least twice as well.
const MIN_ACCURACY: f64 = 0.5;
/// The skills' mean visited positions must spread over at least this much of the valley.
const MIN_POSITION_SPREAD: f64 = 0.1;

#[test]
fn four_skills_on_mountain_car_become_distinguishable() {
    let cfg = TrainConfig {
        env: iterdiayn_envs::EnvId::MountainCar,
        envs: 4,
        skills: 4,
        max_skills: 4,
        episodes: 60,
        max_episode_steps: Some(200),
        hidden: 64,
        batch: 128,
        lr: 1e-3,
        seed: 3,
        ..TrainConfig::default()
    };
    let mut t = Trainer::new(&cfg, CpuBackend::<f32>::new()).unwrap();
    while t.rounds() < cfg.episodes {
        t.iterate().unwrap();
    }
    let skills = t.runs[0].skill_count();
    let evals =
        evaluate(&t.be, &t.agent, cfg.env, cfg.env_options(), cfg.max_episode_steps, skills, 3, Policy::Sampled, 99)
            .unwrap();
    let accuracy = evals.iter().map(|e| e.disc_accuracy).sum::<f64>() / evals.len() as f64;
    let positions: Vec<f64> = evals.iter().map(|e| e.mean_obs[0]).collect();
    let spread =
        positions.iter().cloned().fold(f64::MIN, f64::max) - positions.iter().cloned().fold(f64::MAX, f64::min);
    eprintln!("accuracy {accuracy:.3}, mean positions {positions:?}, spread {spread:.3}");
    assert!(
        accuracy > MIN_ACCURACY,
        "discriminator accuracy {accuracy:.3} on fresh rollouts is not above {MIN_ACCURACY}"
    );
    assert!(spread > MIN_POSITION_SPREAD, "skills' mean positions {positions:?} spread only {spread:.3}");
}

/// A transition cut by the step limit is stored as done under `--time-limit done` and as not
/// done under `bootstrap`. Under `env` (the reference rules' default, the published loop's) it is
/// done only where the environment's own limit cuts the episode, as gym's TimeLimit says `done`
/// there: a shorter `--max-episode-steps` (the published code's 1000 on the walker's 1600)
/// bootstraps.
#[test]
fn the_step_limit_is_stored_as_done_only_when_asked() {
    use iterdiayn_gpu::replay::Layout;
    use iterdiayn_gpu::run::resume::ReplayFile;
    let tmp = tempfile::tempdir().unwrap();
    // Mountain-car never reaches its goal in 5 steps: every episode ends at the limit.
    for (rule, extra, done_every) in [
        ("done", &[][..], Some(5)),
        ("bootstrap", &[][..], None),
        ("env", &[][..], None),
        ("", &["--rules", "reference"][..], None),
    ] {
        let dir = tmp.path().join(format!("run-{rule}-{}", extra.len()));
        let mut args = vec!["--max-episode-steps", "5", "--episodes", "6", "--envs", "1"];
        if !rule.is_empty() {
            args.extend(["--time-limit", rule]);
        }
        args.extend(extra);
        crate::common::ok(&crate::common::tiny(&dir, &args));
        let layout = Layout { obs_dim: 2, act_dim: 1, reward: false };
        let rows = ReplayFile::new(&dir, layout.width()).read(0, 30).unwrap();
        let done: Vec<bool> = rows.chunks(layout.width()).map(|r| r[layout.width() - 1] == 1.0).collect();
        assert_eq!(done.len(), 30, "{rule}");
        let want: Vec<bool> = (0..30).map(|i| done_every.is_some_and(|k| (i + 1) % k == 0)).collect();
        assert_eq!(done, want, "--time-limit {rule} {extra:?}");
    }
    // At the environment's own limit (999 steps, which a random mountain car never beats), the
    // reference rules store the cut as done.
    let own = iterdiayn_envs::spec("mountain-car").unwrap().max_episode_steps;
    let dir = tmp.path().join("run-own-limit");
    let limit = own.to_string();
    let args = ["--max-episode-steps", &limit, "--episodes", "1", "--envs", "1", "--rules", "reference"];
    crate::common::ok(&crate::common::tiny(&dir, &args));
    let layout = Layout { obs_dim: 2, act_dim: 1, reward: false };
    let rows = ReplayFile::new(&dir, layout.width()).read(0, own as u64).unwrap();
    let done: Vec<usize> =
        rows.chunks(layout.width()).enumerate().filter(|(_, r)| r[layout.width() - 1] == 1.0).map(|(i, _)| i).collect();
    assert_eq!(done, [own - 1], "done only at the environment's own limit");
}

/// Under reference rules `metrics.csv`'s `running_log_q` is the published code's "Running
/// logq(z|s)": each round's mean over its steps of −(the step's update's discriminator loss), 0
/// for the steps before the first update, averaged over rounds by x ← 0.99·x + 0.01·round
/// (starting at the first round's). Recomputed here from every step's loss in `log.jsonl`, and
/// so is each round's Diverse1, from every step's mean pseudo-reward.
#[test]
fn the_running_log_q_is_the_published_codes() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("run");
    let args = ["--rules", "reference", "--envs", "1", "--episodes", "5", "--log-every", "1", "--batch", "20"];
    crate::common::ok(&crate::common::tiny(&dir, &args));
    // The discriminator's loss of each step's update, and its batch's mean pseudo-reward at s',
    // by environment step.
    let mut loss_at = std::collections::HashMap::new();
    let mut reward_at = std::collections::HashMap::new();
    let mut last_updates = 0;
    for line in crate::common::read(dir.join("log.jsonl")).lines() {
        let v: serde_json::Value = serde_json::from_str(line).unwrap();
        let (Some(steps), Some(updates)) = (v["env_steps"].as_u64(), v["updates"].as_u64()) else { continue };
        if updates > last_updates {
            assert_eq!(updates, last_updates + 1, "one update per step");
            loss_at.insert(steps, v["losses/discriminator"].as_f64().unwrap());
            reward_at.insert(steps, v["charts/pseudo_reward"].as_f64().unwrap());
            last_updates = updates;
        }
    }
    assert!(loss_at.len() > 60, "updates in most steps");
    let (mut running, mut step) = (0.0f64, 0u64);
    for row in crate::common::csv_rows(dir.join("metrics.csv")) {
        let length: u64 = row[5].parse().unwrap();
        let mean = (step + 1..=step + length).map(|s| loss_at.get(&s).map_or(0.0, |l| -l)).sum::<f64>() / length as f64;
        step += length;
        running = if running == 0.0 { mean } else { 0.99 * running + 0.01 * mean };
        let ours: f64 = row[10].parse().unwrap();
        assert!((ours - running).abs() < 1e-9 * running.abs().max(1.0), "round {}: {ours} against {running}", row[0]);
        // Diverse1 (reference rules, every method): the sum over the round's updates of their
        // batch's 20 pseudo-rewards at s', as the published code's `sum(rewards)`.
        let diverse1: f64 = (step - length + 1..=step).map(|s| reward_at.get(&s).map_or(0.0, |r| 20.0 * r)).sum();
        let ours: f64 = row[8].parse().unwrap();
        assert!(
            (ours - diverse1).abs() < 1e-6 * diverse1.abs().max(1.0),
            "round {}: Diverse1 {ours} against {diverse1}",
            row[0]
        );
    }
    assert!(reward_at.values().any(|&r| r != 0.0), "pseudo-rewards that test the sum");
    assert_eq!(step, 5 * 25, "five rounds of 25 steps");
    // Paper rules leave the column empty.
    let paper = tmp.path().join("paper");
    crate::common::ok(&crate::common::tiny(&paper, &["--episodes", "2"]));
    assert!(crate::common::csv_rows(paper.join("metrics.csv")).iter().all(|r| r[10].is_empty()));
}
