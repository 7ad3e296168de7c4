//! BipedalWalker on the Box2D build (`--features box2d`) against Gymnasium's, through the CLI a
//! researcher uses: `rollout --actions FILE --seed S --out TRAJ` replays Gymnasium's recorded
//! episodes (`envs/tests/data/bipedal_parity.json`, made by `scripts/bipedal_parity.py`) to the
//! same float32 observations, and the heuristic over seeds 0 to 19 walks as far and earns as much
//! as on Gymnasium's walker.
#![cfg(feature = "box2d")]

use crate::common::{csv_rows, floats, ok, run};

const DATA: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/envs/tests/data/bipedal_parity.json");

fn data() -> serde_json::Value {
    serde_json::from_str(&crate::common::read(DATA)).expect("the parity data parses")
}

#[test]
fn rollout_replays_gymnasiums_episodes_from_their_seeds() {
    let d = tempfile::tempdir().unwrap();
    let data = data();
    let sequences = data["sequences"].as_array().unwrap();
    assert!(sequences.len() >= 3);
    for (k, seq) in sequences.iter().enumerate() {
        let (env, seed) = (seq["env"].as_str().unwrap(), seq["seed"].as_u64().unwrap());
        let actions: Vec<Vec<f64>> = seq["actions"].as_array().unwrap().iter().map(floats).collect();
        let file = d.path().join(format!("actions-{k}.csv"));
        let rows: Vec<String> =
            actions.iter().map(|a| a.iter().map(|v| v.to_string()).collect::<Vec<_>>().join(",")).collect();
        std::fs::write(&file, rows.join("\n")).unwrap();
        let traj = d.path().join(format!("traj-{k}.csv"));
        let seed_arg = seed.to_string();
        ok(&run(&[
            "rollout",
            "--env",
            env,
            "--actions",
            file.to_str().unwrap(),
            "--seed",
            &seed_arg,
            "--out",
            traj.to_str().unwrap(),
        ]));
        let steps = csv_rows(&traj);
        assert_eq!(steps.len(), actions.len(), "{env} seed {seed}: one row per recorded step");
        for (t, row) in steps.iter().enumerate() {
            // The observation step t returned: its row's next_obs.
            let obs: Vec<f32> = row[31..55].iter().map(|v| v.parse().unwrap()).collect();
            let want = floats(&seq["obs"][t]);
            for (i, (o, e)) in obs.iter().zip(&want).enumerate() {
                assert_eq!(*o, *e as f32, "{env} seed {seed}, step {t}, observation {i}");
            }
            let reward: f64 = row[30].parse().unwrap();
            let r = seq["reward"][t].as_f64().unwrap();
            assert!((reward - r).abs() <= 1e-6, "{env} seed {seed}, step {t}: reward {reward} against {r}");
            assert_eq!(row[55] == "1", seq["terminated"][t].as_bool().unwrap(), "{env} seed {seed}, step {t}");
        }
    }
}

#[test]
fn the_heuristic_walks_as_on_gymnasiums_walker() {
    let data = data();
    let theirs = data["heuristic"].as_array().unwrap();
    assert_eq!(theirs.len(), 20);
    let o = run(&[
        "rollout",
        "--env",
        "bipedal-walker",
        "--policy",
        "heuristic",
        "--episodes",
        "20",
        "--seed",
        "0",
        "--json",
    ]);
    ok(&o);
    let ours: Vec<serde_json::Value> =
        String::from_utf8_lossy(&o.stdout).lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(ours.len(), 20);
    let mean = |v: &[serde_json::Value], key: &str| v.iter().map(|e| e[key].as_f64().unwrap()).sum::<f64>() / 20.0;
    let (x, ret) = (mean(&ours, "x"), mean(&ours, "return"));
    let (their_x, their_ret) = (mean(theirs, "x"), mean(theirs, "return"));
    assert!((x - their_x).abs() <= 0.05 * their_x.abs(), "mean final x {x:.2} against Gymnasium's {their_x:.2}");
    assert!(
        (ret - their_ret).abs() <= 0.05 * their_ret.abs(),
        "mean return {ret:.2} against Gymnasium's {their_ret:.2}"
    );
}
