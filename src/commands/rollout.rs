//! `iterdiayn-gpu rollout`: episodes of a fixed policy, or a recorded action sequence, with
//! per-episode lines and an optional per-step trajectory CSV.

use std::io::Write;
use std::path::Path;

use iterdiayn_envs::{Env, TimeLimit};

use crate::results::render::Recorder;
use serde_json::json;

use crate::algo::Agent;
use crate::backend::{CpuBackend, MemoryOps};
use crate::cli::{RolloutArgs, RolloutPolicy};
use crate::error::{Error, Result};
use crate::rng::{self, RngKey, Stream};
use crate::run::checkpoint;

/// One finished episode.
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeSummary {
    /// Index from 0.
    pub episode: usize,
    /// Sum of rewards.
    pub ret: f64,
    /// Steps.
    pub length: usize,
    /// Ended inside the task (not by the step limit or the end of the actions).
    pub terminated: bool,
    /// Final forward position.
    pub x: f64,
}

/// A trained skill of a checkpoint, and the environment its run trained on.
struct Trained {
    be: CpuBackend<f32>,
    agent: Agent<CpuBackend<f32>>,
    skill: <CpuBackend<f32> as MemoryOps>::Tensor,
    env: String,
    options: iterdiayn_envs::EnvOptions,
}

impl Trained {
    /// Skill `skill` of the latest checkpoint in `dir`.
    fn load(dir: &Path, skill: usize) -> Result<Self> {
        let be = CpuBackend::<f32>::new();
        let (agent, state) = checkpoint::load(&be, dir)?;
        state.check_skill("--skill", skill, dir)?;
        let skill = be.upload(&[skill as f32], [1, 1, 1]);
        Ok(Self { be, agent, skill, env: state.config.env.name().to_string(), options: state.config.env_options() })
    }

    /// The action in [-1, 1] at `obs`: the mean, or sampled with the noise at position `at` of
    /// the run's rollout stream.
    fn act(&self, obs: &[f32], sampled_at: Option<u64>) -> Vec<f32> {
        let obs_t = self.be.upload(obs, [1, 1, obs.len()]);
        let a = match sampled_at {
            None => self.agent.act_mean(&self.be, &obs_t, &self.skill),
            Some(at) => self.agent.act(&self.be, &obs_t, &self.skill, Stream::RolloutNoise, at),
        };
        self.be.download(&a)
    }
}

/// Read a CSV of actions: one row per step, one column per action value, an optional header.
pub fn read_actions(path: &Path, act_dim: usize) -> Result<Vec<Vec<f32>>> {
    let text = crate::files::read_text(path).map_err(Error::io("read the actions file", path))?;
    let mut rows = Vec::new();
    for (i, line) in text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty()) {
        let parsed: std::result::Result<Vec<f32>, _> = line.split(',').map(|v| v.trim().parse::<f32>()).collect();
        match parsed {
            Ok(row) if row.iter().any(|v| !v.is_finite()) => {
                return Err(Error::Config(format!("{} line {}: an action that is not finite", path.display(), i + 1)))
            }
            Ok(row) if row.len() == act_dim => rows.push(row),
            Ok(row) => {
                return Err(Error::Config(format!(
                    "{} line {}: {} values, but the environment takes {act_dim} per step",
                    path.display(),
                    i + 1,
                    row.len()
                )))
            }
            // A header names the columns: none of its fields is a number.
            Err(_) if i == 0 && line.split(',').all(|v| v.trim().parse::<f32>().is_err()) => {}
            Err(_) => {
                let field = line.split(',').map(str::trim).find(|v| v.parse::<f32>().is_err()).unwrap_or_default();
                return Err(Error::Config(format!(
                    "{} line {}: {field:?} is not a number; each row holds one number per action value",
                    path.display(),
                    i + 1
                )));
            }
        }
    }
    if rows.is_empty() {
        return Err(Error::Config(format!("{} holds no actions", path.display())));
    }
    Ok(rows)
}

/// Run the rollouts `args` asks for; print one line (or JSON object) per episode.
pub fn run(args: &RolloutArgs) -> Result<Vec<EpisodeSummary>> {
    crate::bounds::check("--episodes", args.episodes as u64)?;
    if let Some(steps) = args.max_episode_steps {
        crate::bounds::check("--max-episode-steps", steps as u64)?;
    }
    let trained = args.checkpoint.as_deref().map(|dir| Trained::load(dir, args.skill.unwrap_or(0))).transpose()?;
    // A trained skill plays on its run's environment, in its run's observation.
    if let (Some(t), Some(env)) = (&trained, &args.env) {
        if iterdiayn_envs::EnvId::named(env)? != iterdiayn_envs::EnvId::named(&t.env)? {
            return Err(Error::Config(format!(
                "--env {env}: a trained skill plays on the environment its run trained on ({}); leave --env out",
                t.env
            )));
        }
    }
    let fixed_env = args.env.as_deref().unwrap_or(crate::config::DEFAULT_ENV);
    let env_name = trained.as_ref().map_or(fixed_env, |t| t.env.as_str());
    let flags = args.flags;
    if let (Some(t), Some(flag)) = (
        &trained,
        [
            ("--exclude-current-positions", flags.exclude_current_positions.is_some()),
            ("--contact-forces", flags.contact_forces.is_some()),
        ]
        .into_iter()
        .find_map(|(flag, given)| given.then_some(flag)),
    ) {
        return Err(Error::Config(format!(
            "{flag}: a trained skill plays in the observation its run trained on ({}), which the flag cannot change; leave it out",
            t.env
        )));
    }
    crate::config::check_env_flags(iterdiayn_envs::EnvId::named(env_name)?, &flags)?;
    // A trained skill plays with its run's options; the flags set the noise and the health rule.
    let options = match &trained {
        Some(t) => iterdiayn_envs::EnvOptions {
            reset_noise: flags.reset_noise.or(t.options.reset_noise),
            no_termination: flags.terminate_when_unhealthy.map_or(t.options.no_termination, |end| !end),
            ..t.options
        },
        None => flags.options(),
    };
    let mut env = TimeLimit::new(iterdiayn_envs::make_with(env_name, options)?, args.max_episode_steps);
    let spec = env.spec().clone();
    let (od, ad) = (spec.obs_dim(), spec.act_dim());
    let actions = args.actions.as_deref().map(|p| read_actions(p, ad)).transpose()?;
    let mut controller = match (&actions, args.policy) {
        _ if trained.is_some() => None,
        (None, RolloutPolicy::Heuristic) => Some(iterdiayn_envs::heuristic(fixed_env).ok_or_else(|| {
            Error::Config(format!("{fixed_env} has no heuristic controller; use --policy random or zero"))
        })?),
        _ => None,
    };
    let mut csv = match &args.out {
        Some(p) => {
            // Never over another file, the actions being replayed least of all.
            let f = std::fs::OpenOptions::new().write(true).create_new(true).open(p).map_err(|e| {
                if e.kind() == std::io::ErrorKind::AlreadyExists {
                    Error::Config(format!("--out {} already exists; give a new file or remove that one", p.display()))
                } else {
                    Error::io("create", p)(e)
                }
            })?;
            let mut w = std::io::BufWriter::new(f);
            // One row per step, as Gymnasium's step and Minari's datasets pair them: the
            // observation the action was taken in (the reset observation first), the action,
            // the reward, the observation it led to, and how the step ended.
            let obs: String = (0..od).map(|i| format!(",obs_{i}")).collect();
            let act: String = (0..ad).map(|i| format!(",act_{i}")).collect();
            let next: String = (0..od).map(|i| format!(",next_obs_{i}")).collect();
            writeln!(w, "episode,step{obs}{act},reward{next},terminated,truncated").map_err(Error::io("write", p))?;
            Some((w, p.clone()))
        }
        None => None,
    };
    let key = RngKey::new(args.seed, Stream::RolloutNoise);
    let mut draws = 0u64;
    let mut out = Vec::new();
    let (mut obs, mut a) = (vec![0.0f32; od], vec![0.0f32; ad]);
    if let Some(dir) = &args.render {
        crate::files::create_folder(dir).map_err(Error::io("create", dir))?;
    }
    for episode in 0..args.episodes {
        // Episode e is Gymnasium's reset(seed=S+e) (on environments that draw as Gymnasium's do).
        env.reset(args.seed.wrapping_add(episode as u64), &mut obs);
        let mut video = match &args.render {
            Some(dir) => Some(Recorder::create(&dir.join(format!("episode-{episode}.gif")), env.scene().step_seconds)?),
            None => None,
        };
        if args.policy == RolloutPolicy::Heuristic && actions.is_none() && trained.is_none() {
            controller = iterdiayn_envs::heuristic(fixed_env);
        }
        let (mut ret, mut length, mut terminated) = (0.0, 0usize, false);
        loop {
            match (&trained, &actions, &mut controller, args.policy) {
                (Some(t), _, _, _) => {
                    let unit = t.act(&obs, args.sampled.then_some(draws));
                    draws += ad as u64;
                    a.copy_from_slice(&spec.scale_actions(&unit));
                }
                (None, Some(rows), _, _) => match rows.get(length) {
                    Some(row) => a.copy_from_slice(row),
                    None => break,
                },
                (None, None, Some(c), _) => c.act(&obs, &mut a),
                (None, None, None, RolloutPolicy::Zero) => a.fill(0.0),
                (None, None, None, _) => {
                    for (i, v) in a.iter_mut().enumerate() {
                        *v = spec.act_low[i] + rng::uniform(key, draws) * (spec.act_high[i] - spec.act_low[i]);
                        draws += 1;
                    }
                }
            }
            if let Some(rec) = &mut video {
                rec.capture(&env.scene(), env.ground_position())?;
            }
            let before: String = obs.iter().map(|v| format!(",{v}")).collect();
            let s = env.step(&a, &mut obs);
            if env.unstable() {
                let why = iterdiayn_envs::UNSTABLE_WHY;
                return Err(Error::Config(match options.reset_noise {
                    Some(noise) => format!(
                        "--reset-noise {} is more than {env_name}'s simulation can hold: in step {} of episode {episode}, {why}",
                        crate::bounds::shown(noise),
                        length + 1
                    ),
                    None => format!("{env_name}'s simulation failed in step {} of episode {episode}: {why}", length + 1),
                }));
            }
            ret += s.reward;
            if let Some((w, p)) = &mut csv {
                let next: String = obs.iter().map(|v| format!(",{v}")).collect();
                let act_s: String = a.iter().map(|v| format!(",{v}")).collect();
                let (term, trunc) = (u8::from(s.terminated), u8::from(s.truncated));
                writeln!(w, "{episode},{length}{before}{act_s},{}{next},{term},{trunc}", s.reward)
                    .map_err(Error::io("write", p.as_path()))?;
            }
            length += 1;
            terminated = s.terminated;
            if s.terminated || s.truncated {
                break;
            }
        }
        if let Some(rec) = video {
            rec.finish(&env.scene(), env.ground_position())?;
        }
        let e = EpisodeSummary { episode, ret, length, terminated, x: env.forward_position() };
        if args.json {
            println!(
                "{}",
                json!({ "episode": e.episode, "return": e.ret, "length": e.length, "terminated": e.terminated, "x": e.x })
            );
        } else {
            println!(
                "episode {:>3}: return {:>9.2}  length {:>5}  x {:>7.2}{}",
                e.episode,
                e.ret,
                e.length,
                e.x,
                if e.terminated { "  (terminated)" } else { "" }
            );
        }
        out.push(e);
    }
    if let Some((mut w, p)) = csv {
        w.flush().map_err(Error::io("write", p.as_path()))?;
    }
    if !args.json {
        let n = out.len() as f64;
        let mean = out.iter().map(|e| e.ret).sum::<f64>() / n;
        let sd = (out.iter().map(|e| (e.ret - mean).powi(2)).sum::<f64>() / n).sqrt();
        let len = out.iter().map(|e| e.length as f64).sum::<f64>() / n;
        let x = out.iter().map(|e| e.x).sum::<f64>() / n;
        println!("{} episodes: return {mean:.2} ± {sd:.2}, length {len:.1}, x {x:.2}", out.len());
    }
    Ok(out)
}
