//! `iterdiayn-gpu rollout`: per-episode JSON, the per-step trajectory CSV, replayed actions.

use crate::common::{ok, run};

#[test]
fn json_lines_and_the_trajectory_csv_agree() {
    let d = tempfile::tempdir().unwrap();
    let csv = d.path().join("traj.csv");
    let o = run(&[
        "rollout",
        "--env",
        "bipedal-walker",
        "--policy",
        "heuristic",
        "--episodes",
        "2",
        "--seed",
        "3",
        "--max-episode-steps",
        "120",
        "--json",
        "--out",
        csv.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let eps: Vec<serde_json::Value> =
        String::from_utf8(o.stdout).unwrap().lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(eps.len(), 2);
    for (i, e) in eps.iter().enumerate() {
        for key in ["episode", "return", "length", "terminated", "x"] {
            assert!(e.get(key).is_some(), "{key} missing: {e}");
        }
        assert_eq!(e["episode"], i);
    }
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    // episode, step, obs (24), act (4), reward, next_obs (24), terminated, truncated.
    assert_eq!(header.len(), 2 + 24 + 4 + 1 + 24 + 2);
    assert_eq!(
        (header[0], header[1], header[2], header[25], header[26], header[29], header[30], header[31], header[54]),
        ("episode", "step", "obs_0", "obs_23", "act_0", "act_3", "reward", "next_obs_0", "next_obs_23")
    );
    assert_eq!(&header[55..], ["terminated", "truncated"]);
    let rows: Vec<Vec<f64>> = lines.map(|l| l.split(',').map(|v| v.parse().unwrap()).collect()).collect();
    let (obs, next) = (|r: &Vec<f64>| r[2..26].to_vec(), |r: &Vec<f64>| r[31..55].to_vec());
    // Episodes follow one another; each restarts the step count at 0.
    let mut start = 0;
    for (i, e) in eps.iter().enumerate() {
        let len = e["length"].as_u64().unwrap() as usize;
        let ep = &rows[start..start + len];
        assert!(ep.iter().enumerate().all(|(t, r)| r[0] == i as f64 && r[1] == t as f64));
        // Each row's observation is the one its action was taken in: the last row's next one.
        assert!(ep.windows(2).all(|w| obs(&w[1]) == next(&w[0])), "(s, a, r, s') rows");
        // The first row holds the reset observation: the walker starts with its hull level and
        // still (the hull's angle, angular velocity and velocities are the first four values).
        assert!(obs(&ep[0])[..4].iter().all(|v| v.abs() < 0.05), "{:?}", obs(&ep[0]));
        let ret: f64 = ep.iter().map(|r| r[30]).sum();
        assert!((ret - e["return"].as_f64().unwrap()).abs() < 1e-6);
        let last = ep.last().unwrap();
        assert_eq!(last[55] == 1.0, e["terminated"].as_bool().unwrap());
        assert!(last[55] == 1.0 || last[56] == 1.0, "the last row ends the episode");
        assert!(ep[..len - 1].iter().all(|r| r[55] == 0.0 && r[56] == 0.0));
        start += len;
    }
    assert_eq!(start, rows.len());
    // The heuristic moves forward from the start pad (x0 ≈ 4.67) in its 120 steps.
    assert!(eps[0]["x"].as_f64().unwrap() > 5.5, "{}", eps[0]);
}

#[test]
fn replayed_actions_reproduce_the_recorded_trajectory() {
    let d = tempfile::tempdir().unwrap();
    let (first, again, actions) = (d.path().join("a.csv"), d.path().join("b.csv"), d.path().join("actions.csv"));
    let o = run(&[
        "rollout",
        "--env",
        "bipedal-walker",
        "--policy",
        "random",
        "--seed",
        "5",
        "--max-episode-steps",
        "40",
        "--out",
        first.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = std::fs::read_to_string(&first).unwrap();
    let acts: String =
        text.lines().map(|l| l.split(',').skip(26).take(4).collect::<Vec<_>>().join(",")).map(|l| l + "\n").collect();
    std::fs::write(&actions, acts).unwrap();
    let o = run(&[
        "rollout",
        "--env",
        "bipedal-walker",
        "--actions",
        actions.to_str().unwrap(),
        "--seed",
        "5",
        "--out",
        again.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let b = std::fs::read_to_string(&again).unwrap();
    // Same start (seed 5) and the same actions: the same trajectory, the header line aside
    // (the replay stops at the end of the rows, so its last row is not truncated).
    let strip = |s: &str| s.lines().skip(1).map(|l| l.rsplit_once(',').unwrap().0.to_string()).collect::<Vec<_>>();
    assert_eq!(strip(&text), strip(&b));
}

#[test]
fn bad_rollout_input_is_refused_clearly() {
    let d = tempfile::tempdir().unwrap();
    let bad = d.path().join("bad.csv");
    std::fs::write(&bad, "a,b\n0.1,0.2\n").unwrap();
    let o = run(&["rollout", "--env", "bipedal-walker", "--actions", bad.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("2 values, but the environment takes 4"), "{err}");
    // A row with a field that is not a number is named by the field, even as the first line
    // (which is a header only where none of its fields is a number).
    for (text, line) in [("0.1,0.2,0.3,0.4,\n", 1), ("t,h,k,l\n0.1,0.2,x,0.4\n", 2)] {
        std::fs::write(&bad, text).unwrap();
        let o = run(&["rollout", "--env", "bipedal-walker", "--actions", bad.to_str().unwrap()]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(
            !o.status.success() && err.contains(&format!("line {line}: ")) && err.contains("is not a number"),
            "{err}"
        );
    }
    let o = run(&["rollout", "--env", "walker", "--policy", "zero"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("unknown environment 'walker'") && !err.contains("panicked"), "{err}");
}

#[test]
fn a_trained_skill_plays_from_its_checkpoint_on_its_runs_environment() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("r");
    ok(&crate::common::tiny(&out, &[]));
    let r = out.to_str().unwrap();
    let episodes = |extra: &[&str]| -> Vec<serde_json::Value> {
        let o = run(&[&["rollout", "--checkpoint", r, "--episodes", "2", "--json"], extra].concat());
        ok(&o);
        String::from_utf8_lossy(&o.stdout).lines().map(|l| serde_json::from_str(l).unwrap()).collect()
    };
    // Mean actions repeat; the run's environment is mountain-car (the default --env is not).
    let mean = episodes(&["--skill", "1"]);
    assert_eq!(mean, episodes(&["--skill", "1"]));
    assert!(mean.iter().all(|e| (-1.2..=0.6).contains(&e["x"].as_f64().unwrap())), "{mean:?}");
    assert_ne!(mean, episodes(&["--skill", "1", "--sampled"]));
    assert_ne!(mean, episodes(&["--skill", "0"]));
    let bad = run(&["rollout", "--checkpoint", r, "--skill", "3"]);
    assert!(String::from_utf8_lossy(&bad.stderr).contains("--skill 3 is not a skill of the run"), "{bad:?}");
    // The run's observation is its own: a flag that would change it is refused, not ignored.
    let bad = run(&["rollout", "--checkpoint", r, "--skill", "0", "--exclude-current-positions", "false"]);
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(!bad.status.success() && err.contains("plays in the observation its run trained on"), "{err}");
    // So is its environment: another --env is refused, not played on the run's; its own is fine.
    let bad = run(&["rollout", "--checkpoint", r, "--skill", "0", "--env", "hopper"]);
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(
        !bad.status.success() && err.contains("plays on the environment its run trained on (mountain-car)"),
        "{err}"
    );
    assert_eq!(mean, episodes(&["--skill", "1", "--env", "mountain-car"]));
    // A checkpoint is named by its run's folder: its file, or nothing, is said as such.
    let file = out.join("checkpoint.safetensors");
    let bad = run(&["rollout", "--checkpoint", file.to_str().unwrap(), "--skill", "0"]);
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(
        !bad.status.success() && err.contains(&format!("is a file: a run is named by its folder (here {r})")),
        "{err}"
    );
    let missing = d.path().join("missing");
    let bad = run(&["rollout", "--checkpoint", missing.to_str().unwrap(), "--skill", "0"]);
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(!bad.status.success() && err.contains("there is no run folder at"), "{err}");
}

/// The environment flags only where the environment has them, in `rollout` as in `train`: a
/// flag the environment would ignore is refused in one sentence.
#[test]
fn environment_flags_the_environment_lacks_are_refused() {
    let d = tempfile::tempdir().unwrap();
    for (extra, says) in [
        (&["--exclude-current-positions", "false"][..], "an option of the MuJoCo environments"),
        (&["--contact-forces", "false"][..], "an option of ant and humanoid"),
        (&["--reset-noise", "0.1"][..], "--reset-noise is an option of the MuJoCo environments"),
        (&["--reset-noise", "-1"][..], "--reset-noise must be zero or positive"),
        (&["--terminate-when-unhealthy", "false"][..], "an option of ant, walker2d, humanoid"),
    ] {
        let o =
            run(&[&["rollout", "--env", "mountain-car", "--policy", "zero", "--episodes", "1"][..], extra].concat());
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success() && err.contains(says) && !err.contains("panicked"), "rollout {extra:?}: {err}");
        let o = crate::common::tiny(&d.path().join("r"), extra);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success() && err.contains(says), "train {extra:?}: {err}");
        assert!(!d.path().join("r").join("metrics.csv").exists(), "{extra:?} started a run");
    }
}
