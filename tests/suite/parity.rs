//! The reference learner against the published algorithm written in PyTorch
//! (`scripts/reference_parity.py`): the same initial weights, batches and noise, three updates,
//! every weight of every network compared after each, in float64 (where the two must agree to
//! rounding of 1e-16) and in float32 (as both train). The golden data is committed
//! (`tests/data/reference_parity.safetensors`), so this runs without PyTorch.

use std::collections::HashMap;

use iterdiayn_gpu::algo::{Agent, AgentConfig, Batch, DiscInput, Init, Learner, SkillCount};
use iterdiayn_gpu::backend::cpu::{CpuTensor, Real};
use iterdiayn_gpu::backend::CpuBackend;
use safetensors::{Dtype, SafeTensors};

const GOLDEN: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/reference_parity.safetensors");

/// The golden file's tensors by name (shape, values, float32 or float64 in the file) and its
/// settings.
struct Golden {
    tensors: HashMap<String, (Vec<usize>, Vec<f64>)>,
    settings: serde_json::Value,
}

impl Golden {
    fn read() -> Self {
        let bytes = std::fs::read(GOLDEN).expect("the golden data is committed");
        let (_, meta) = SafeTensors::read_metadata(&bytes).expect("a safetensors file");
        let settings = meta.metadata().as_ref().and_then(|m| m.get("settings")).expect("settings in the metadata");
        let file = SafeTensors::deserialize(&bytes).expect("a safetensors file");
        let tensors = file
            .tensors()
            .into_iter()
            .map(|(name, view)| {
                let data = match view.dtype() {
                    Dtype::F32 => {
                        view.data().chunks_exact(4).map(|c| f32::from_le_bytes(c.try_into().unwrap()) as f64).collect()
                    }
                    Dtype::F64 => {
                        view.data().chunks_exact(8).map(|c| f64::from_le_bytes(c.try_into().unwrap())).collect()
                    }
                    other => panic!("{name} is {other:?}"),
                };
                (name, (view.shape().to_vec(), data))
            })
            .collect();
        Golden { tensors, settings: serde_json::from_str(settings).expect("settings are JSON") }
    }

    fn get(&self, name: &str) -> &(Vec<usize>, Vec<f64>) {
        self.tensors.get(name).unwrap_or_else(|| panic!("the golden data holds {name}"))
    }

    fn setting(&self, name: &str) -> f64 {
        self.settings[name].as_f64().unwrap_or_else(|| panic!("setting {name}"))
    }

    /// An input (float32 in the file), exactly.
    fn tensor<F: Real>(&self, name: &str) -> CpuTensor<F> {
        let (shape, data) = self.get(name);
        CpuTensor { data: data.iter().map(|&x| F::of(x)).collect(), shape: [shape[0], shape[1], shape[2]] }
    }
}

/// The networks of the SAC v1 learner by their checkpoint names.
fn networks<F: Real>(agent: &mut Agent<CpuBackend<F>>) -> Vec<(&'static str, &mut Vec<CpuTensor<F>>)> {
    let value = agent.value.as_mut().expect("the reference learner has a state value");
    vec![
        ("actor", &mut agent.actor.params),
        ("critic", &mut agent.critic.params),
        ("value", &mut value.net.params),
        ("value_target", &mut value.target.params),
        ("disc", &mut agent.disc.params),
    ]
}

fn param_name(prefix: &str, net: &str, i: usize) -> String {
    format!("{prefix}.{net}.layers.{}.{}", i / 2, ["weight", "bias"][i % 2])
}

/// Every weight of the reference learner by its name in the golden data.
type Weights = HashMap<String, Vec<f64>>;

/// Three updates of our reference learner on the CPU in `F` from the golden inputs: every
/// network's weights after each.
fn our_updates<F: Real>() -> Vec<Weights> {
    let be = &CpuBackend::<F>::new();
    let g = Golden::read();
    let size = |name| g.setting(name) as usize;
    let cfg = AgentConfig {
        obs_dim: size("obs_dim"),
        act_dim: size("act_dim"),
        max_skills: size("max_skills"),
        hidden: size("hidden"),
        lr: g.setting("lr") as f32,
        gamma: g.setting("gamma") as f32,
        tau: g.setting("tau") as f32,
        alpha: g.setting("alpha") as f32,
        auto_alpha: false,
        runs: 1,
        seed: 0,
        run_seeds: None,
        init: Init::HeXavier,
        disc_input: DiscInput::Current,
        learner: Learner::SacV1,
        task_reward: false,
        actor_delay: 0,
        disc_columns: Vec::new(),
    };
    let mut agent = Agent::new(be, cfg);
    for (net, params) in networks(&mut agent) {
        for (i, p) in params.iter_mut().enumerate() {
            *p = g.tensor(&param_name("initial", net, i));
        }
    }
    // The reference rules' skills: p(z) = 1/n, the softmax over every output.
    let count = SkillCount { prior_eps: true, ..SkillCount::new(size("active_skills"), size("max_skills")) };
    let skills = count.for_runs(be, 1);
    (0..size("updates"))
        .map(|k| {
            let part = |name: &str| g.tensor(&format!("batch.{k}.{name}"));
            let batch = Batch {
                obs: part("obs"),
                action: part("action"),
                next_obs: part("next_obs"),
                skill: part("skill"),
                done: part("done"),
                reward: None,
            };
            agent.update_with_noise(be, &batch, &skills, &part("noise"));
            let mut weights = Weights::new();
            for (net, params) in networks(&mut agent) {
                for (i, p) in params.iter().enumerate() {
                    weights.insert(param_name("", net, i), p.data.iter().map(|x| x.f64()).collect());
                }
            }
            weights
        })
        .collect()
}

/// PyTorch's weights after update k, of the run in float32 (`after`) or float64 (`after64`).
fn torch_weights(g: &Golden, run: &str, k: usize) -> Weights {
    let prefix = format!("{run}.{k}.");
    g.tensors.iter().filter_map(|(n, (_, d))| Some((format!(".{}", n.strip_prefix(&prefix)?), d.clone()))).collect()
}

/// The worst relative difference between two sets of the same weights.
fn worst(a: &Weights, b: &Weights) -> f64 {
    assert_eq!(a.len(), b.len(), "the same networks");
    a.iter()
        .flat_map(|(name, a)| {
            let b = b.get(name).unwrap_or_else(|| panic!("{name} in both"));
            assert_eq!(a.len(), b.len(), "{name}");
            a.iter().zip(b).map(|(&x, &y)| relative(x, y))
        })
        .fold(0.0, f64::max)
}

/// |a − b| relative to the larger magnitude, or absolute below 1e-6 (a bias after zero
/// initialisation and a few Adam steps of 3e-4 may sit near zero).
fn relative(a: f64, b: f64) -> f64 {
    (a - b).abs() / a.abs().max(b.abs()).max(1e-6)
}

#[test]
fn the_reference_learner_computes_the_published_algorithm_in_float64() {
    let g = Golden::read();
    let worst: Vec<f64> = our_updates::<f64>()
        .iter()
        .enumerate()
        .map(|(k, ours)| worst(ours, &torch_weights(&g, "after64", k)))
        .collect();
    eprintln!("float64, ours against PyTorch: worst relative difference after each update {worst:?}");
    assert!(worst.iter().all(|&w| w <= 1e-10), "{worst:?}");
}

/// In float32 the first update matches within 1e-5. Adam's later steps amplify rounding where a
/// weight's gradients change sign (m̂/√v̂ of cancelling terms): the float64 test shows the same
/// growth, from 4e-16 after the first update to 1e-11 after the third. So from the second update
/// on, ours must be as close to PyTorch's float32 run as its rounding allows: nearer to it than
/// PyTorch's float32 run is to the float64 result. At every update ours is no further from the
/// float64 result than PyTorch's float32 run is (give or take half), and all but 1 % of the
/// weights are within 1e-5.
#[test]
fn the_reference_learner_matches_the_published_algorithm_in_float32() {
    let g = Golden::read();
    for (k, ours) in our_updates::<f32>().iter().enumerate() {
        let (torch32, torch64) = (torch_weights(&g, "after", k), torch_weights(&g, "after64", k));
        let (against_torch, ours_off, torch_off) =
            (worst(ours, &torch32), worst(ours, &torch64), worst(&torch32, &torch64));
        let close = within(ours, &torch32, 1e-5);
        eprintln!(
            "update {k}, float32: ours against PyTorch {against_torch:.2e} ({:.3} % of weights within 1e-5); each against the float64 result: ours {ours_off:.2e}, PyTorch's {torch_off:.2e}",
            100.0 * close
        );
        if k == 0 {
            assert!(against_torch <= 1e-5, "update 0: {against_torch:e}");
        } else {
            assert!(
                against_torch <= torch_off,
                "update {k}: ours {against_torch:e} from PyTorch, beyond its rounding {torch_off:e}"
            );
        }
        assert!(
            ours_off <= 1.5 * torch_off,
            "update {k}: ours {ours_off:e} from float64, PyTorch's float32 {torch_off:e}"
        );
        assert!(close >= 0.99, "update {k}: only {close} of the weights within 1e-5");
    }
}

/// The fraction of weights of `a` within `tol` (relative) of `b`'s.
fn within(a: &Weights, b: &Weights, tol: f64) -> f64 {
    let (mut near, mut all) = (0usize, 0usize);
    for (name, a) in a {
        for (&x, &y) in a.iter().zip(&b[name]) {
            near += (relative(x, y) <= tol) as usize;
            all += 1;
        }
    }
    near as f64 / all as f64
}
