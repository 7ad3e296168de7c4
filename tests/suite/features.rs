//! `--disc-features`: the discriminator's input is the chosen columns of the observation, in
//! order, and nothing else; the actor still reads every column; a run records its features and
//! resumes with them; features an environment's observation does not hold are refused.

use iterdiayn_gpu::algo::{Agent, AgentConfig, SkillCount, Skills};
use iterdiayn_gpu::backend::cpu::CpuBackend;
use iterdiayn_gpu::backend::prelude::*;

use crate::common::fixture::agent_config;
use crate::common::{ok, read, run, tiny};

fn scores(agent: &Agent<CpuBackend<f32>>, be: &CpuBackend<f32>, obs: &[f32], rows: usize) -> Vec<f32> {
    let obs_t = be.upload(obs, [1, rows, obs.len() / rows]);
    let z = be.upload(&vec![1.0; rows], [1, rows, 1]);
    let skills = Skills::new(be, vec![SkillCount::new(3, 3)]);
    be.download(&agent.discriminate(be, &obs_t, &z, &skills).0)
}

#[test]
fn the_discriminator_reads_only_the_chosen_columns() {
    let be = CpuBackend::<f32>::new();
    let cfg = AgentConfig { disc_columns: vec![3, 0], ..agent_config(5, 2, 3, 16, 1) };
    let agent = Agent::new(&be, cfg);
    // Its first layer takes two inputs; the actor's still takes the whole observation and z.
    let disc_weights: usize = agent.disc.params.iter().map(|t| be.shape(t).iter().product::<usize>()).sum();
    assert_eq!(disc_weights, 2 * 16 + 16 + 16 * 16 + 16 + 16 * 3 + 3);
    let first_actor = be.shape(&agent.actor.params[0]);
    assert!(first_actor.contains(&(5 + 3)), "actor's first layer {first_actor:?}");

    let rows = 4;
    let obs: Vec<f32> = (0..rows * 5).map(|i| ((i * 37 % 11) as f32 - 5.0) / 3.0).collect();
    let base = scores(&agent, &be, &obs, rows);
    for col in 0..5 {
        let mut moved = obs.clone();
        for r in 0..rows {
            moved[r * 5 + col] += 1.5;
        }
        let after = scores(&agent, &be, &moved, rows);
        if col == 3 || col == 0 {
            assert_ne!(after, base, "column {col} is a feature: moving it changes q(z|s)");
        } else {
            assert_eq!(after, base, "column {col} is not a feature: q(z|s) must not see it");
        }
    }
    // The order counts: the features are (obs[3], obs[0]), not (obs[0], obs[3]).
    let mut swapped = obs.clone();
    for r in 0..rows {
        swapped.swap(r * 5, r * 5 + 3);
    }
    let reordered = Agent::new(&be, AgentConfig { disc_columns: vec![0, 3], ..agent_config(5, 2, 3, 16, 1) });
    assert_eq!(scores(&reordered, &be, &swapped, rows), base);
}

#[test]
fn a_run_keeps_its_features_and_resumes_with_them() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("x");
    ok(&tiny(&out, &["--disc-features", "x", "--checkpoint-every", "2"]));
    let config = read(out.join("config.toml"));
    assert!(config.contains("disc_features = \"x\""), "{config}");
    let checkpoint = read(out.join("checkpoint.json"));
    assert!(checkpoint.contains("\"disc_columns\""), "the agent records its columns");
    // Going on from it rebuilds a discriminator of the same width.
    ok(&run(&["train", "--resume", out.to_str().unwrap(), "--episodes", "8"]));
    let rounds = read(out.join("metrics.csv")).lines().count() - 1;
    assert_eq!(rounds, 8);
}

#[test]
fn features_the_observation_lacks_are_refused_in_one_sentence() {
    let d = tempfile::tempdir().unwrap();
    for (extra, says) in [
        (&["--disc-features", "xy"][..], "moves along x only"),
        (&["--disc-features", "0,7"][..], "observation index 7"),
        (&["--disc-features", "1,1"][..], "an index twice"),
        (&["--disc-features", "q"][..], "all, xy, x"),
        (&["--disc-features", "x", "--rules", "reference"][..], "no counterpart in the published code"),
        (&["--exclude-current-positions", "false"][..], "an option of the MuJoCo environments"),
        (&["--contact-forces", "false"][..], "an option of ant and humanoid"),
    ] {
        let o = tiny(&d.path().join("r"), extra);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success() && err.contains(says), "{extra:?}: {err}");
        assert!(!err.contains("panicked"), "{err}");
        assert!(!d.path().join("r").join("metrics.csv").exists(), "{extra:?} started a run");
    }
}
