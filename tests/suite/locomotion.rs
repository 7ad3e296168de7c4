//! The MuJoCo suite through the CLI: `rollout --actions` replays Gymnasium's recorded sequences
//! to the same rewards and observations, the observation options change the widths Gymnasium's
//! do, and a run trains with the discriminator on the body's position.
#![cfg(feature = "mujoco")]

use crate::common::{csv_rows, ok, read, run, tiny};

/// Gymnasium 1.4.0's observation widths: by default, with the position kept, without contact
/// forces (where the body has them).
#[test]
fn observation_widths_are_gymnasiums() {
    use iterdiayn_envs::EnvOptions;
    let with_positions = EnvOptions { include_positions: true, ..Default::default() };
    let without_forces = EnvOptions { no_contact_forces: true, ..Default::default() };
    for (env, default, positions, forces) in [
        ("half-cheetah", 17, 18, None),
        ("ant", 105, 107, Some(27)),
        ("walker2d", 17, 18, None),
        ("swimmer", 8, 10, None),
        ("humanoid", 348, 350, Some(270)),
    ] {
        let dims = |o| iterdiayn_envs::spec_with(env, o).unwrap().obs_dim();
        assert_eq!(dims(EnvOptions::default()), default, "{env}");
        assert_eq!(dims(with_positions), positions, "{env} with positions");
        if let Some(f) = forces {
            assert_eq!(dims(without_forces), f, "{env} without contact forces");
        }
        let spec = iterdiayn_envs::spec_with(env, with_positions).unwrap();
        assert_eq!(spec.position_columns.len(), if ["half-cheetah", "walker2d"].contains(&env) { 1 } else { 2 });
        assert!(iterdiayn_envs::spec(env).unwrap().position_columns.is_empty());
        assert_eq!(spec.max_episode_steps, 1000);
    }
}

#[test]
fn rollout_replays_gymnasiums_sequences() {
    let d = tempfile::tempdir().unwrap();
    for (env, case, extra) in [
        ("ant", "uniform-1", &[][..]),
        ("half-cheetah", "with-positions", &["--exclude-current-positions", "false"][..]),
        ("humanoid", "no-contact-forces", &["--contact-forces", "false"][..]),
        ("walker2d", "no-termination", &["--terminate-when-unhealthy", "false"][..]),
    ] {
        let path = format!("{}/envs/tests/data/{env}_parity.json", env!("CARGO_MANIFEST_DIR"));
        let data: serde_json::Value = serde_json::from_str(&read(&path)).unwrap();
        let case = data["cases"].as_array().unwrap().iter().find(|c| c["name"] == case).unwrap();
        let actions = d.path().join(format!("{env}.csv"));
        let rows: Vec<String> = case["actions"]
            .as_array()
            .unwrap()
            .iter()
            .map(|a| a.as_array().unwrap().iter().map(|x| x.to_string()).collect::<Vec<_>>().join(","))
            .collect();
        std::fs::write(&actions, rows.join("\n")).unwrap();
        let out = d.path().join(format!("{env}-trajectory.csv"));
        let mut args = vec!["rollout", "--env", env, "--reset-noise", "0", "--actions", actions.to_str().unwrap()];
        args.extend_from_slice(&["--out", out.to_str().unwrap()]);
        args.extend_from_slice(extra);
        ok(&run(&args));
        let steps = csv_rows(&out);
        assert_eq!(steps.len(), rows.len(), "{env}: one row per recorded step");
        let od = case["start"].as_array().unwrap().len();
        let ad = case["actions"][0].as_array().unwrap().len();
        for (t, row) in steps.iter().enumerate() {
            let reward: f64 = row[2 + od + ad].parse().unwrap();
            let want = case["reward"][t].as_f64().unwrap();
            assert!((reward - want).abs() <= 1e-5 * want.abs().max(1.0), "{env} step {t}: {reward} vs {want}");
            let next: Vec<f64> = row[3 + od + ad..3 + 2 * od + ad].iter().map(|v| v.parse().unwrap()).collect();
            for (i, (o, e)) in next.iter().zip(case["obs"][t].as_array().unwrap()).enumerate() {
                let e = e.as_f64().unwrap();
                assert!((o - e).abs() <= 1e-5 * e.abs().max(1.0), "{env} step {t} obs {i}: {o} vs {e}");
            }
            let terminated = row[3 + 2 * od + ad] == "true" || row[3 + 2 * od + ad] == "1";
            assert_eq!(terminated, case["terminated"][t].as_bool().unwrap(), "{env} step {t}");
        }
    }
}

#[test]
fn a_half_cheetah_run_learns_skills_on_its_x() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("cheetah");
    let flags = ["--env", "half-cheetah", "--exclude-current-positions", "false", "--disc-features", "x"];
    ok(&tiny(&out, &[&flags[..], &["--episodes", "3", "--envs", "2"]].concat()));
    let config = read(out.join("config.toml"));
    assert!(
        config.contains("disc_features = \"x\"") && config.contains("exclude_current_positions = false"),
        "{config}"
    );
    // Without the position in the observation there is no x to see.
    let o = tiny(&d.path().join("refused"), &["--env", "ant", "--disc-features", "xy"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("--exclude-current-positions false"), "{err}");
    let o = tiny(&d.path().join("refused"), &["--env", "half-cheetah", "--contact-forces", "true"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("an option of ant and humanoid"), "{err}");
}

/// A run trained with `--terminate-when-unhealthy false` keeps the rule off where its skills play,
/// and `rollout --checkpoint` may turn it back on: the same skill, from the same start, then ends
/// at its fall instead of running to the step limit.
#[test]
fn a_trained_runs_health_rule_plays_with_it_and_the_flag_turns_it_back_on() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("walker");
    let o = out.to_str().unwrap();
    let args = ["--env", "walker2d", "--terminate-when-unhealthy", "false", "--envs", "2", "--episodes", "2"];
    let small = ["--max-episode-steps", "30", "--hidden", "16", "--batch", "16", "--env-threads", "1", "--out", o];
    ok(&run(&[&["train"][..], &args, &small].concat()));
    assert!(read(out.join("config.toml")).contains("terminate_when_unhealthy = false"));
    let play = |extra: &[&str]| -> serde_json::Value {
        let base = ["rollout", "--checkpoint", o, "--skill", "0", "--max-episode-steps", "1000", "--reset-noise", "0"];
        let got = run(&[&base[..], &["--json"], extra].concat());
        ok(&got);
        serde_json::from_str(String::from_utf8_lossy(&got.stdout).lines().next().unwrap()).unwrap()
    };
    let on_through = play(&[]);
    assert_eq!((on_through["length"].as_u64(), on_through["terminated"].as_bool()), (Some(1000), Some(false)));
    let ends = play(&["--terminate-when-unhealthy", "true"]);
    assert!(ends["terminated"] == true && ends["length"].as_u64().unwrap() < 1000, "{ends}");
}
