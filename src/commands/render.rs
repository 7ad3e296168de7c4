//! `iterdiayn-gpu render`: play skills of a run's checkpoint with mean actions and write a GIF
//! of each episode, and with `--all-skills` a contact sheet of them all.

use std::path::Path;

use iterdiayn_envs::{Env, TimeLimit};

use crate::backend::{CpuBackend, MemoryOps};
use crate::cli::RenderArgs;
use crate::config::TrainConfig;
use crate::error::{Error, Result};
use crate::results::render::{self, Recorded, Recorder};
use crate::run::checkpoint;
use crate::run::names;

/// One played episode.
#[derive(Debug, Clone)]
pub struct Played {
    /// The video.
    pub video: Recorded,
    /// The environment's return.
    pub ret: f64,
    /// Steps.
    pub length: usize,
    /// How far forward the agent ended.
    pub x: f64,
}

/// Play one episode of `env` from `seed`, each action from `act` (observation in, action in the
/// environment's bounds out), into a new GIF at `path`.
pub fn play(env: &mut dyn Env, seed: u64, path: &Path, mut act: impl FnMut(&[f32], &mut [f32])) -> Result<Played> {
    let (od, ad) = (env.spec().obs_dim(), env.spec().act_dim());
    let (mut obs, mut a) = (vec![0.0f32; od], vec![0.0f32; ad]);
    env.reset(seed, &mut obs);
    let mut rec = Recorder::create(path, env.scene().step_seconds)?;
    let (mut ret, mut length) = (0.0, 0);
    loop {
        rec.capture(&env.scene(), env.ground_position())?;
        act(&obs, &mut a);
        let s = env.step(&a, &mut obs);
        ret += s.reward;
        length += 1;
        if s.terminated || s.truncated {
            return Ok(Played {
                video: rec.finish(&env.scene(), env.ground_position())?,
                ret,
                length,
                x: env.forward_position(),
            });
        }
    }
}

/// Which of a run's skills [`render_run`] plays.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Skills {
    /// One skill.
    One(usize),
    /// Every skill the run ended with, and a contact sheet of them all.
    All,
}

/// `iterdiayn-gpu render`.
pub fn render(args: &RenderArgs) -> Result<()> {
    if let Some(steps) = args.max_episode_steps {
        crate::bounds::check("--max-episode-steps", steps as u64)?;
    }
    let skills = match (args.skill, args.all_skills) {
        (Some(k), _) => Skills::One(k),
        (None, true) => Skills::All,
        (None, false) => return Err(Error::Config("give --skill K or --all-skills".into())),
    };
    render_run(&args.run, skills, &args.out, args.seed, args.max_episode_steps)
}

/// Play `skills` of the run in `dir` from its latest checkpoint with mean actions, each episode
/// from `seed` and cut at `max_episode_steps` (default: the run's own; checked by the caller),
/// into a GIF per skill in `out` (and a contact sheet where all are played).
pub fn render_run(dir: &Path, skills: Skills, out: &Path, seed: u64, max_episode_steps: Option<usize>) -> Result<()> {
    if !dir.join(names::CONFIG).exists() {
        return Err(crate::run::not_a_run_folder(dir));
    }
    let cfg = TrainConfig::load(&dir.join(names::CONFIG))?;
    let be = CpuBackend::<f32>::new();
    let (agent, state) = checkpoint::load(&be, dir)?;
    let n = state.n_skills;
    let played: Vec<usize> = match skills {
        Skills::One(k) => {
            state.check_skill("--skill", k, dir)?;
            vec![k]
        }
        Skills::All => (0..n).collect(),
    };
    crate::files::create_folder(out).map_err(Error::io("create", out))?;
    let inner = cfg.env.make(cfg.env_options())?;
    let mut env = TimeLimit::new(inner, max_episode_steps.or(cfg.max_episode_steps));
    let spec = env.spec().clone();
    let od = spec.obs_dim();
    let mut rows = Vec::new();
    for &k in &played {
        let z = be.upload(&[k as f32], [1, 1, 1]);
        let path = out.join(format!("skill-{k}.gif"));
        let episode = play(&mut env, seed, &path, |obs, a| {
            let mean = be.download(&agent.act_mean(&be, &be.upload(obs, [1, 1, od]), &z));
            a.copy_from_slice(&spec.scale_actions(&mean));
        })?;
        println!(
            "skill {k}: return {:.2}, length {}, x {:.2}: {} ({} frames)",
            episode.ret,
            episode.length,
            episode.x,
            path.display(),
            episode.video.frames
        );
        rows.push((format!("skill {k}\nreturn {:.1}\nx {:.2}", episode.ret, episode.x), episode.video));
    }
    if skills == Skills::All {
        let sheet = out.join("contact-sheet.png");
        let refs: Vec<(String, &Recorded)> = rows.iter().map(|(l, v)| (l.clone(), v)).collect();
        render::contact_sheet(&refs, 8, &sheet)?;
        println!("contact sheet: {}", sheet.display());
    }
    Ok(())
}
