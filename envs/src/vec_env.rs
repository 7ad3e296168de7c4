//! N copies of an environment stepped in parallel.

use rayon::prelude::*;

use crate::{Env, EnvError, EnvId, EnvOptions, EnvSpec, SplitMix64, TimeLimit};

/// The result of stepping every copy once.
#[derive(Debug, Clone, Default)]
pub struct VecStep {
    /// The observation each copy reached, `[n, obs_dim]`: for a copy whose episode ended, its
    /// final observation (the first observation of its next episode is in [`VecEnv::obs`]).
    pub next_obs: Vec<f32>,
    /// Each copy's reward.
    pub reward: Vec<f64>,
    /// Each copy's episode ended inside the task.
    pub terminated: Vec<bool>,
    /// Each copy's episode was cut by the step limit.
    pub truncated: Vec<bool>,
    /// Where each copy's body stood after the step ([`Env::ground_position`]), before a reset.
    pub position: Vec<[f64; 2]>,
    /// Each copy's physics met a state it could not simulate in the episode of this step and
    /// reset itself ([`Env::unstable`]): its observations since are not the environment's.
    pub unstable: Vec<bool>,
}

/// One thread's share of a step: its copies, their observation, next observation, reward,
/// terminated and truncated slices, and their actions.
type Chunk<'a> = (
    (
        (((&'a mut [Copy], &'a mut [f32]), &'a mut [f32]), (&'a mut [f64], &'a mut [[f64; 2]])),
        ((&'a mut [bool], &'a mut [bool]), &'a mut [bool]),
    ),
    &'a [f32],
);

struct Copy {
    env: TimeLimit,
    /// The seed of the run the copy belongs to, and its index in that run.
    seed: u64,
    index: u64,
    episode: u64,
    /// The actions of the episode in flight, so far.
    actions: Vec<f32>,
}

impl Copy {
    /// Start the copy's current episode.
    fn reset(&mut self, obs: &mut [f32]) {
        self.actions.clear();
        self.env.reset(episode_seed(self.seed, self.index, self.episode), obs);
    }

    /// Step the episode in flight with `action`, writing the observation it leads to.
    fn step(&mut self, action: &[f32], next: &mut [f32]) -> crate::Step {
        self.actions.extend_from_slice(action);
        self.env.step(action, next)
    }
}

/// Where one copy stands: the number of its episode in flight and the actions taken in it so
/// far. Every environment here starts each episode from its own seed and steps
/// deterministically, so this names the copy's whole state (MuJoCo's physics, the rapier world,
/// the car) exactly, and [`VecEnv::restore`] rebuilds it by playing the actions again.
#[derive(Debug, Clone, PartialEq)]
pub struct CopyState {
    /// Episodes the copy finished before the one in flight.
    pub episode: u64,
    /// The episode's actions so far, `[steps, act_dim]`, as they were given to [`VecEnv::step`].
    pub actions: Vec<f32>,
}

/// The seed copy `copy` of a run seeded `seed` resets its `episode`-th episode (from 0) with: the
/// first episode of copy i starts from seed + i, as Gymnasium's vector environments seed their
/// copies (so on the Box2D walker, copy i's first episode is Gymnasium's `reset(seed=seed + i)`);
/// later episodes from a seed mixed from all three (Gymnasium would draw them on from the first
/// episode's generator instead).
pub fn episode_seed(seed: u64, copy: u64, episode: u64) -> u64 {
    match episode {
        0 => seed.wrapping_add(copy),
        _ => SplitMix64::mix(&[seed, copy, episode]),
    }
}

/// `n` copies of one environment, stepped on a thread pool of their own; or `n` copies for each
/// of several runs (seeds), all on that one pool.
///
/// Copies whose episode ends are reset at once. Copy `i`'s `e`-th episode starts from
/// [`episode_seed`]`(seed, i, e)`, so trajectories depend neither on the number of threads nor on
/// the other runs stepped beside.
pub struct VecEnv {
    copies: Vec<Copy>,
    spec: EnvSpec,
    pool: rayon::ThreadPool,
    obs: Vec<f32>,
    last: VecStep,
}

impl VecEnv {
    /// `n` copies of the environment `name`, episodes truncated after `max_episode_steps`
    /// (`None`: the environment's own limit), stepped on `threads` threads.
    pub fn new(
        name: &str,
        n: usize,
        max_episode_steps: Option<usize>,
        threads: usize,
        seed: u64,
    ) -> Result<Self, EnvError> {
        Self::with_options(name, EnvOptions::default(), n, max_episode_steps, threads, seed)
    }

    /// As [`VecEnv::new`], with environment options.
    pub fn with_options(
        name: &str,
        options: EnvOptions,
        n: usize,
        max_episode_steps: Option<usize>,
        threads: usize,
        seed: u64,
    ) -> Result<Self, EnvError> {
        Self::of_runs(EnvId::named(name)?, options, &[seed], n, max_episode_steps, threads)
    }

    /// `n` copies for each of the runs of `seeds`, run by run (copy `i` of run p is copy
    /// `p·n + i`), stepped on `threads` threads: each run's copies step as a `VecEnv` of its
    /// seed alone would step them.
    pub fn of_runs(
        env: EnvId,
        options: EnvOptions,
        seeds: &[u64],
        n: usize,
        max_episode_steps: Option<usize>,
        threads: usize,
    ) -> Result<Self, EnvError> {
        if n == 0 || seeds.is_empty() {
            return Err(EnvError::Invalid("the number of environment copies must be at least 1".into()));
        }
        if threads == 0 {
            return Err(EnvError::Invalid("the number of environment threads must be at least 1".into()));
        }
        if max_episode_steps == Some(0) {
            return Err(EnvError::Invalid("the episode step limit must be at least 1".into()));
        }
        let copies = seeds
            .iter()
            .flat_map(|&seed| (0..n as u64).map(move |index| (seed, index)))
            .map(|(seed, index)| {
                let env = TimeLimit::new(env.make(options)?, max_episode_steps);
                Ok(Copy { env, seed, index, episode: 0, actions: Vec::new() })
            })
            .collect::<Result<Vec<_>, EnvError>>()?;
        let mut spec = copies[0].env.spec().clone();
        if let Some(limit) = max_episode_steps {
            spec.max_episode_steps = limit;
        }
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .thread_name(|i| format!("env-{i}"))
            .build()
            .map_err(|e| EnvError::Invalid(format!("could not start the environment threads: {e}")))?;
        let total = copies.len();
        let obs = vec![0.0; total * spec.obs_dim()];
        let last = VecStep {
            next_obs: obs.clone(),
            reward: vec![0.0; total],
            terminated: vec![false; total],
            truncated: vec![false; total],
            position: vec![[0.0; 2]; total],
            unstable: vec![false; total],
        };
        let mut venv = Self { copies, spec, pool, obs, last };
        venv.reset();
        Ok(venv)
    }

    /// The environment's spec (with the step limit in force).
    pub fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    /// Number of copies.
    pub fn len(&self) -> usize {
        self.copies.len()
    }

    /// Always false: a VecEnv has at least one copy.
    pub fn is_empty(&self) -> bool {
        self.copies.is_empty()
    }

    /// The observation each copy acts on next, `[n, obs_dim]`.
    pub fn obs(&self) -> &[f32] {
        &self.obs
    }

    /// Steps taken in each copy's current episode.
    pub fn elapsed(&self, copy: usize) -> usize {
        self.copies[copy].env.elapsed()
    }

    /// Start every copy's episode counter again and reset all copies.
    pub fn reset(&mut self) -> &[f32] {
        let od = self.spec.obs_dim();
        for (copy, obs) in self.copies.iter_mut().zip(self.obs.chunks_mut(od)) {
            copy.episode = 0;
            copy.reset(obs);
        }
        &self.obs
    }

    /// Where copy `copy` stands now.
    pub fn copy_state(&self, copy: usize) -> CopyState {
        let c = &self.copies[copy];
        CopyState { episode: c.episode, actions: c.actions.clone() }
    }

    /// Put every copy where `states` say (one per copy): start its episode in flight from that
    /// episode's seed and take its actions again. An error when a state does not fit: the wrong
    /// number of copies, actions not whole rows, or an episode that ends before its last action.
    pub fn restore(&mut self, states: &[CopyState]) -> Result<(), EnvError> {
        let (od, ad) = (self.spec.obs_dim(), self.spec.act_dim());
        if states.len() != self.copies.len() {
            return Err(EnvError::Invalid(format!(
                "the saved state has {} environment copies where this run has {}",
                states.len(),
                self.copies.len()
            )));
        }
        let mut next = vec![0.0; od];
        for (i, (copy, state)) in self.copies.iter_mut().zip(states).enumerate() {
            if !state.actions.len().is_multiple_of(ad) {
                return Err(EnvError::Invalid(format!(
                    "the saved actions of copy {i} are not whole rows of {ad} values"
                )));
            }
            let obs = &mut self.obs[i * od..(i + 1) * od];
            copy.episode = state.episode;
            copy.reset(obs);
            let rows = state.actions.len() / ad;
            for (t, action) in state.actions.chunks(ad).enumerate() {
                let step = copy.step(action, &mut next);
                if (step.terminated || step.truncated) && t + 1 < rows {
                    return Err(EnvError::Invalid(format!(
                        "the saved episode of copy {i} ends at step {} of its {rows} actions",
                        t + 1
                    )));
                }
                obs.copy_from_slice(&next);
            }
        }
        Ok(())
    }

    /// Step every copy with its row of `actions` (`[n, act_dim]`), resetting copies that finish.
    pub fn step(&mut self, actions: &[f32]) -> &VecStep {
        let (od, ad, n) = (self.spec.obs_dim(), self.spec.act_dim(), self.copies.len());
        assert_eq!(actions.len(), n * ad, "actions must be [copies, act_dim]");
        let threads = self.pool.current_num_threads();
        let chunk = n.div_ceil(threads);
        let last = &mut self.last;
        let work = self
            .copies
            .chunks_mut(chunk)
            .zip(self.obs.chunks_mut(chunk * od))
            .zip(last.next_obs.chunks_mut(chunk * od))
            .zip(last.reward.chunks_mut(chunk).zip(last.position.chunks_mut(chunk)))
            .zip(
                last.terminated
                    .chunks_mut(chunk)
                    .zip(last.truncated.chunks_mut(chunk))
                    .zip(last.unstable.chunks_mut(chunk)),
            )
            .zip(actions.chunks(chunk * ad))
            .collect::<Vec<_>>();
        let run = |(((((copies, obs), next), (rew, pos)), ((term, trunc), unstable)), act): Chunk<'_>| {
            for (j, copy) in copies.iter_mut().enumerate() {
                let next = &mut next[j * od..(j + 1) * od];
                let step = copy.step(&act[j * ad..(j + 1) * ad], next);
                rew[j] = step.reward;
                term[j] = step.terminated;
                trunc[j] = step.truncated;
                pos[j] = copy.env.ground_position();
                unstable[j] = copy.env.unstable();
                let obs = &mut obs[j * od..(j + 1) * od];
                if step.terminated || step.truncated {
                    copy.episode += 1;
                    copy.reset(obs);
                } else {
                    obs.copy_from_slice(next);
                }
            }
        };
        if work.len() == 1 {
            // One chunk: step it here, without waking the pool.
            work.into_iter().for_each(run);
        } else {
            self.pool.install(|| work.into_par_iter().for_each(run));
        }
        &self.last
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::make;

    type Trajectory = Vec<(Vec<f32>, Vec<f64>, Vec<bool>, Vec<bool>)>;

    fn trajectory(threads: usize) -> Trajectory {
        let mut venv = VecEnv::new("mountain-car", 7, Some(50), threads, 11).unwrap();
        let mut rng = SplitMix64::new(3);
        (0..180)
            .map(|_| {
                let actions: Vec<f32> = (0..7).map(|_| rng.uniform(-1.0, 1.0) as f32).collect();
                let s = venv.step(&actions).clone();
                (venv.obs().to_vec(), s.reward, s.terminated, s.truncated)
            })
            .collect()
    }

    #[test]
    fn thread_count_does_not_change_trajectories() {
        let one = trajectory(1);
        assert_eq!(one, trajectory(2));
        assert_eq!(one, trajectory(3));
        // Episodes of 50 steps: 180 steps cross three resets, each from a new start.
        assert!(one[49].3.iter().all(|&t| t));
        assert_ne!(one[48].0, one[49].0);
    }

    #[test]
    fn parallel_stepping_matches_copies_stepped_one_by_one() {
        let mut venv = VecEnv::new("mountain-car", 5, None, 2, 4).unwrap();
        let mut singles: Vec<_> = (0..5u64)
            .map(|i| {
                let mut env = TimeLimit::new(make("mountain-car").unwrap(), None);
                let mut obs = vec![0.0; 2];
                env.reset(episode_seed(4, i, 0), &mut obs);
                (env, obs)
            })
            .collect();
        for (i, (_, obs)) in singles.iter().enumerate() {
            assert_eq!(&venv.obs()[2 * i..2 * i + 2], &obs[..]);
        }
        for t in 0..100 {
            let actions: Vec<f32> = (0..5).map(|i| ((t * 7 + i * 3) % 11) as f32 / 5.0 - 1.0).collect();
            let step = venv.step(&actions).clone();
            for (i, (env, obs)) in singles.iter_mut().enumerate() {
                let s = env.step(&actions[i..i + 1], obs);
                assert_eq!(&step.next_obs[2 * i..2 * i + 2], &obs[..]);
                assert_eq!(step.reward[i], s.reward);
            }
        }
    }

    #[test]
    fn a_restored_copy_steps_as_the_one_never_stopped() {
        for name in ["mountain-car", "bipedal-walker"] {
            let ad = crate::spec(name).unwrap().act_dim();
            let mut going = VecEnv::new(name, 3, Some(40), 2, 7).unwrap();
            let mut rng = SplitMix64::new(5);
            let mut act = |_: usize| -> Vec<f32> { (0..3 * ad).map(|_| rng.uniform(-1.0, 1.0) as f32).collect() };
            // 90 steps of 40-step episodes (or sooner falls): copies are mid-episode, some past resets.
            for t in 0..90 {
                going.step(&act(t));
            }
            let states: Vec<CopyState> = (0..3).map(|c| going.copy_state(c)).collect();
            assert!(states.iter().any(|s| s.episode > 0), "{name}: some copy has reset");
            let mut restored = VecEnv::new(name, 3, Some(40), 1, 7).unwrap();
            restored.restore(&states).unwrap();
            assert_eq!(restored.obs(), going.obs(), "{name}");
            for t in 90..150 {
                let a = act(t);
                let (x, y) = (going.step(&a).clone(), restored.step(&a).clone());
                assert_eq!(x.next_obs, y.next_obs, "{name}, step {t}");
                assert_eq!((x.reward, x.terminated, x.truncated), (y.reward, y.terminated, y.truncated));
                assert_eq!(going.obs(), restored.obs());
            }
        }
    }

    #[test]
    fn states_that_do_not_fit_are_refused() {
        let mut venv = VecEnv::new("mountain-car", 2, Some(5), 1, 0).unwrap();
        let ok = CopyState { episode: 1, actions: vec![0.5; 3] };
        assert!(venv.restore(std::slice::from_ref(&ok)).is_err(), "one state for two copies");
        let long = CopyState { episode: 0, actions: vec![0.5; 9] };
        let err = venv.restore(&[ok, long]).unwrap_err().to_string();
        assert!(err.contains("copy 1") && err.contains("step 5"), "{err}");
    }

    #[test]
    fn impossible_settings_are_errors() {
        assert!(VecEnv::new("mountain-car", 0, None, 1, 0).is_err());
        assert!(VecEnv::new("mountain-car", 1, None, 0, 0).is_err());
        assert!(VecEnv::new("mountain-car", 1, Some(0), 1, 0).is_err());
        let err = VecEnv::new("moon-car", 1, None, 1, 0).err().unwrap().to_string();
        assert!(err.contains("moon-car") && err.contains("mountain-car"), "{err}");
    }

    #[test]
    fn runs_stepped_together_are_the_runs_stepped_alone() {
        let seeds = [4, 9, 5];
        let mut together = VecEnv::of_runs(EnvId::MountainCar, EnvOptions::default(), &seeds, 3, Some(30), 2).unwrap();
        let mut alone: Vec<_> =
            seeds.iter().map(|&s| VecEnv::new("mountain-car", 3, Some(30), 1, s).unwrap()).collect();
        assert_eq!(together.len(), 9);
        for t in 0..70 {
            // Episodes of 30 steps: resets happen on the way.
            let actions: Vec<f32> = (0..9).map(|i| ((t * 5 + i * 3) % 13) as f32 / 6.0 - 1.0).collect();
            let step = together.step(&actions).clone();
            for (p, venv) in alone.iter_mut().enumerate() {
                let s = venv.step(&actions[3 * p..3 * p + 3]).clone();
                assert_eq!(&step.next_obs[6 * p..6 * p + 6], &s.next_obs[..]);
                assert_eq!(&step.reward[3 * p..3 * p + 3], &s.reward[..]);
                assert_eq!(&step.truncated[3 * p..3 * p + 3], &s.truncated[..]);
                assert_eq!(&together.obs()[6 * p..6 * p + 6], venv.obs());
            }
        }
        assert_ne!(alone[0].obs(), alone[1].obs(), "another seed gives other starts");
    }
}
