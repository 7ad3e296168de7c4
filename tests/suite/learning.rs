//! Learning: DIAYN on MountainCarContinuous with 4 skills learns skills its discriminator can
//! tell apart on fresh rollouts, and the skills visit measurably different states.

use iterdiayn_gpu::backend::CpuBackend;
use iterdiayn_gpu::config::TrainConfig;
use iterdiayn_gpu::eval::{evaluate, Policy};
use iterdiayn_gpu::train::Trainer;

/// Chance is 1/4 for four skills; the trained discriminator must do at least twice as well.
const MIN_ACCURACY: f64 = 0.5;
/// The skills' mean visited positions must spread over at least this much of the valley.
const MIN_POSITION_SPREAD: f64 = 0.1;

#[test]
fn four_skills_on_mountain_car_become_distinguishable() {
    let cfg = TrainConfig {
        env: "mountain-car".into(),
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
        evaluate(&t.be, &t.agent, &cfg.env, cfg.env_options(), cfg.max_episode_steps, skills, 3, Policy::Sampled, 99)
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

/// A transition cut by the step limit is stored as done under `--time-limit done` (the published
/// code's rule, and the reference rules' default) and as not done under `bootstrap`.
#[test]
fn the_step_limit_is_stored_as_done_only_when_asked() {
    use iterdiayn_gpu::replay::Layout;
    use iterdiayn_gpu::run::resume::ReplayFile;
    let tmp = tempfile::tempdir().unwrap();
    // Mountain-car never reaches its goal in 5 steps: every episode ends at the limit.
    for (rule, extra, done_every) in
        [("done", &[][..], Some(5)), ("bootstrap", &[][..], None), ("", &["--rules", "reference"][..], Some(5))]
    {
        let dir = tmp.path().join(format!("run-{rule}-{}", extra.len()));
        let mut args = vec!["--max-episode-steps", "5", "--episodes", "6", "--envs", "1"];
        if !rule.is_empty() {
            args.extend(["--time-limit", rule]);
        }
        args.extend(extra);
        crate::common::ok(&crate::common::tiny(&dir, &args));
        let layout = Layout { obs_dim: 2, act_dim: 1 };
        let rows = ReplayFile::new(&dir, layout.width()).read(0, 30).unwrap();
        let done: Vec<bool> = rows.chunks(layout.width()).map(|r| r[layout.width() - 1] == 1.0).collect();
        assert_eq!(done.len(), 30, "{rule}");
        let want: Vec<bool> = (0..30).map(|i| done_every.is_some_and(|k| (i + 1) % k == 0)).collect();
        assert_eq!(done, want, "--time-limit {rule} {extra:?}");
    }
}
