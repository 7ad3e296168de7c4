//! The replay buffer: a ring of transitions in one device tensor, one row per transition with
//! columns `obs | action | next_obs | skill | done` (structure of arrays by column block), and
//! `reward` for a fine-tune on the task's reward.
//!
//! Skill discovery stores no reward: the DIAYN pseudo-reward is computed when a batch is sampled.

use crate::algo::Batch;
use crate::backend::Backend;
use crate::error::{Error, Result};
use crate::rng::{AxisKey, RowDraw, Seeds, Stream};

/// Column layout of a transition row.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Layout {
    /// Observation width.
    pub obs_dim: usize,
    /// Action width.
    pub act_dim: usize,
    /// Whether a row ends with the environment's reward (a fine-tune's).
    pub reward: bool,
}

impl Layout {
    /// Numbers per transition.
    pub fn width(&self) -> usize {
        self.block_widths().iter().sum()
    }

    /// Widths of the column blocks: obs, action, next_obs, skill, done, and reward where rows
    /// hold it.
    pub fn block_widths(&self) -> Vec<usize> {
        let mut widths = vec![self.obs_dim, self.act_dim, self.obs_dim, 1, 1];
        if self.reward {
            widths.push(1);
        }
        widths
    }

    /// Append one transition to `row`; `reward` is kept only where the layout holds it.
    #[allow(clippy::too_many_arguments)]
    pub fn push(
        &self,
        row: &mut Vec<f32>,
        obs: &[f32],
        action: &[f32],
        next_obs: &[f32],
        skill: usize,
        done: bool,
        reward: f32,
    ) {
        debug_assert!(obs.len() == self.obs_dim && next_obs.len() == self.obs_dim && action.len() == self.act_dim);
        row.extend_from_slice(obs);
        row.extend_from_slice(action);
        row.extend_from_slice(next_obs);
        row.push(skill as f32);
        row.push(if done { 1.0 } else { 0.0 });
        if self.reward {
            row.push(reward);
        }
    }
}

/// A ring buffer of transitions on the backend's device for each of P runs, one tensor per
/// column block (so that no single device buffer outgrows what a GPU can bind). The runs step
/// together, so each holds as many transitions as the others.
pub struct Replay<B: Backend> {
    /// obs, action, next_obs, skill, done: `[P, capacity, width]` each.
    blocks: Vec<B::Tensor>,
    layout: Layout,
    runs: usize,
    capacity: usize,
    len: usize,
    head: usize,
    seeds: Seeds,
    draw: RowDraw,
    sampled: u64,
    added: u64,
}

/// Where a replay buffer stands: transitions added to each run's ring so far (its length and
/// head follow) and batch rows drawn (the replay stream's position).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub struct ReplayPosition {
    /// Transitions added to each run's ring since the start.
    pub added: u64,
    /// Rows drawn into batches since the start.
    pub sampled: u64,
}

impl<B: Backend> Replay<B> {
    /// An empty buffer of `capacity` transitions for each of `runs` runs; run p's batches are
    /// drawn from the replay stream of its seed, `seeds.run(p)`. An error when one column block
    /// would not fit in a device buffer.
    pub fn new(be: &B, layout: Layout, capacity: usize, runs: usize, seeds: Seeds) -> Result<Self> {
        let widths = layout.block_widths();
        let widest = widths.iter().max().copied().unwrap_or(1);
        if capacity.saturating_mul(widest).saturating_mul(runs) > be.max_elements() {
            let runs_note = if runs > 1 { format!(" for each of {runs} runs") } else { String::new() };
            return Err(Error::Config(format!(
                "--buffer-size {capacity}{runs_note} needs {} MB for its observations, more than the {} MB one buffer of {} may hold; lower --buffer-size to {} or less",
                (capacity * widest * runs) as u64 * 4 / 1_000_000,
                be.max_elements() * 4 / 1_000_000,
                be.name(),
                be.max_elements() / widest / runs
            )));
        }
        let blocks = widths.iter().map(|&w| be.zeros([runs, capacity, w])).collect();
        Ok(Self {
            blocks,
            layout,
            runs,
            capacity,
            len: 0,
            head: 0,
            seeds,
            draw: RowDraw::WithReplacement,
            sampled: 0,
            added: 0,
        })
    }

    /// The same buffer drawing its batches' rows as `draw` says (with replacement unless told).
    pub fn drawing(self, draw: RowDraw) -> Self {
        Self { draw, ..self }
    }

    /// Transitions each run's ring holds.
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// Where the buffer stands.
    pub fn position(&self) -> ReplayPosition {
        ReplayPosition { added: self.added, sampled: self.sampled }
    }

    /// Put a one-run buffer where `at` says, holding `rows`: the newest transitions, the last
    /// of them added `at.added`-th (as many as the ring keeps: `min(added, capacity)`).
    pub fn restore(&mut self, be: &B, at: ReplayPosition, rows: &[f32]) -> Result<()> {
        let w = self.layout.width();
        let keep = (at.added as usize).min(self.capacity);
        if self.runs != 1 || rows.len() != keep * w {
            return Err(Error::Checkpoint(format!(
                "the saved replay buffer holds {} transitions where its position needs {keep}",
                rows.len() / w
            )));
        }
        // Transition i (counted from the start) sits at ring position i mod capacity.
        let first = at.added - keep as u64;
        let start = (first % self.capacity as u64) as usize;
        let (tail, head) = rows.split_at(((self.capacity - start).min(keep)) * w);
        (self.head, self.len, self.added) = (start, 0, first);
        self.extend(be, tail);
        self.extend(be, head);
        debug_assert_eq!((self.added, self.len), (at.added, keep));
        self.sampled = at.sampled;
        Ok(())
    }

    /// Transitions held by each run.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether the buffer holds nothing.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Append rows made with [`Layout::push`], as many for each run, run 0's first,
    /// overwriting the oldest when full.
    pub fn extend(&mut self, be: &B, rows: &[f32]) {
        let w = self.layout.width();
        let widths = self.layout.block_widths();
        assert!(rows.len().is_multiple_of(w * self.runs), "as many whole transitions for each run");
        let per_run = rows.len() / w / self.runs;
        let mut done = 0;
        while done < per_run {
            let n = (per_run - done).min(self.capacity - self.head);
            for p in 0..self.runs {
                let run_rows = &rows[(p * per_run + done) * w..(p * per_run + done + n) * w];
                let mut start = 0;
                for (block, &bw) in self.blocks.iter_mut().zip(&widths) {
                    let part: Vec<f32> =
                        run_rows.chunks(w).flat_map(|r| r[start..start + bw].iter().copied()).collect();
                    be.write_rows(block, p * self.capacity + self.head, &part);
                    start += bw;
                }
            }
            self.head = (self.head + n) % self.capacity;
            self.len = (self.len + n).min(self.capacity);
            self.added += n as u64;
            done += n;
        }
    }

    /// `batch` transitions of each run, `[P, batch, ·]`, drawn uniformly (with or without
    /// replacement, as [`Replay::drawing`] set) from positions of the run's replay stream that no
    /// other batch uses. Without replacement the buffer must hold a batch.
    pub fn sample(&mut self, be: &B, batch: usize) -> Batch<B::Tensor> {
        assert!(self.len > 0, "sampling from an empty replay buffer");
        let key = AxisKey::new(self.seeds.clone(), Stream::Replay);
        let blocks: Vec<&B::Tensor> = self.blocks.iter().collect();
        let mut columns = be.sample_rows(&blocks, &key, self.sampled, self.len, batch, self.draw).into_iter();
        let mut next = || columns.next().unwrap_or_else(|| unreachable!("a column per block"));
        let (obs, action, next_obs, skill, done) = (next(), next(), next(), next(), next());
        let reward = self.layout.reward.then(next);
        self.sampled += batch as u64;
        Batch { obs, action, next_obs, skill, done, reward }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::backend::prelude::*;
    use crate::backend::CpuBackend;

    #[test]
    fn batches_drawn_without_replacement_hold_no_transition_twice() {
        let be = CpuBackend::<f32>::new();
        let layout = Layout { obs_dim: 1, act_dim: 1, reward: false };
        let mut rows = Vec::new();
        for t in 0..300 {
            layout.push(&mut rows, &[t as f32], &[0.0], &[0.0], 0, false, 0.0);
        }
        let draws = |draw: RowDraw| {
            let mut replay = Replay::new(&be, layout, 300, 1, Seeds::From(7)).unwrap().drawing(draw);
            replay.extend(&be, &rows);
            (0..20)
                .map(|_| {
                    let mut obs: Vec<i64> =
                        be.download(&replay.sample(&be, 256).obs).iter().map(|&x| x as i64).collect();
                    obs.sort_unstable();
                    obs.dedup();
                    obs.len()
                })
                .collect::<Vec<usize>>()
        };
        // 256 of 300 rows: with replacement a batch all but surely repeats some; without, never.
        assert!(draws(RowDraw::WithReplacement).iter().all(|&distinct| distinct < 256));
        assert!(draws(RowDraw::WithoutReplacement).iter().all(|&distinct| distinct == 256));
    }

    #[test]
    fn ring_keeps_the_newest_and_batches_hold_whole_transitions() {
        let be = CpuBackend::<f32>::new();
        let layout = Layout { obs_dim: 2, act_dim: 1, reward: false };
        let mut replay = Replay::new(&be, layout, 5, 1, Seeds::From(0)).unwrap();
        let mut rows = Vec::new();
        for t in 0..7 {
            let x = t as f32;
            layout.push(&mut rows, &[x, x + 0.5], &[-x], &[x + 1.0, x + 1.5], t % 3, t == 6, 0.0);
        }
        replay.extend(&be, &rows[..3 * layout.width()]);
        assert_eq!(replay.len(), 3);
        replay.extend(&be, &rows[3 * layout.width()..]);
        assert_eq!(replay.len(), 5);
        let batch = replay.sample(&be, 200);
        let obs = be.download(&batch.obs);
        let mut seen = std::collections::BTreeSet::new();
        for i in 0..200 {
            let x = obs[2 * i];
            seen.insert(x as i32);
            assert_eq!(obs[2 * i + 1], x + 0.5);
            assert_eq!(be.download(&batch.action)[i], -x);
            assert_eq!(be.download(&batch.next_obs)[2 * i], x + 1.0);
            assert_eq!(be.download(&batch.skill)[i], (x as usize % 3) as f32);
            assert_eq!(be.download(&batch.done)[i], if x == 6.0 { 1.0 } else { 0.0 });
        }
        // Transitions 0 and 1 were overwritten; 2..=6 remain and are all drawn.
        assert_eq!(seen.into_iter().collect::<Vec<_>>(), vec![2, 3, 4, 5, 6]);
    }

    #[test]
    fn a_restored_buffer_draws_as_the_one_it_was_saved_from() {
        let be = CpuBackend::<f32>::new();
        let layout = Layout { obs_dim: 1, act_dim: 1, reward: false };
        let mut rows = Vec::new();
        for t in 0..11 {
            let x = t as f32;
            layout.push(&mut rows, &[x], &[-x], &[x + 0.5], t % 2, false, 0.0);
        }
        let w = layout.width();
        // 11 transitions in a ring of 4: it wrapped twice and holds 7..=10.
        let mut going = Replay::new(&be, layout, 4, 1, Seeds::From(3)).unwrap();
        going.extend(&be, &rows[..6 * w]);
        going.sample(&be, 5);
        going.extend(&be, &rows[6 * w..]);
        let at = going.position();
        assert_eq!(at, ReplayPosition { added: 11, sampled: 5 });
        let mut restored = Replay::new(&be, layout, 4, 1, Seeds::From(3)).unwrap();
        assert!(restored.restore(&be, at, &rows[6 * w..]).is_err(), "five rows for a ring of four");
        restored.restore(&be, at, &rows[7 * w..]).unwrap();
        assert_eq!(restored.len(), 4);
        for _ in 0..3 {
            let (a, b) = (going.sample(&be, 9), restored.sample(&be, 9));
            assert_eq!(be.download(&a.obs), be.download(&b.obs));
            assert_eq!(be.download(&a.skill), be.download(&b.skill));
        }
        // And added after, both rings stay the same.
        going.extend(&be, &rows[..2 * w]);
        restored.extend(&be, &rows[..2 * w]);
        assert_eq!(be.download(&going.sample(&be, 16).obs), be.download(&restored.sample(&be, 16).obs));
    }

    #[test]
    fn each_run_keeps_its_own_ring_and_draws_as_a_one_run_buffer_of_its_seed() {
        // Consecutive seeds (--runs) and a grid's, which repeat and skip.
        for seeds in [vec![9, 10, 11], vec![9, 2, 9]] {
            each_run_draws_as_alone(&seeds);
        }
    }

    fn each_run_draws_as_alone(seeds: &[u64]) {
        let be = CpuBackend::<f32>::new();
        let layout = Layout { obs_dim: 1, act_dim: 1, reward: false };
        let (runs, capacity) = (seeds.len(), 4);
        let mut together = Replay::new(&be, layout, capacity, runs, Seeds::of(seeds)).unwrap();
        let mut apart: Vec<_> =
            seeds.iter().map(|&s| Replay::new(&be, layout, capacity, 1, Seeds::From(s)).unwrap()).collect();
        // Three steps of two copies each; run p's transitions carry 100·p.
        for step in 0..3 {
            let mut rows = Vec::new();
            for (p, one) in apart.iter_mut().enumerate() {
                let mut run_rows = Vec::new();
                for c in 0..2 {
                    let x = (100 * p + 10 * step + c) as f32;
                    layout.push(&mut run_rows, &[x], &[-x], &[x + 0.5], c, false, 0.0);
                }
                one.extend(&be, &run_rows);
                rows.extend(run_rows);
            }
            together.extend(&be, &rows);
        }
        assert_eq!(together.len(), capacity);
        for _ in 0..2 {
            let batch = together.sample(&be, 30);
            assert_eq!(be.shape(&batch.obs), [runs, 30, 1]);
            let obs = be.download(&batch.obs);
            for (p, one) in apart.iter_mut().enumerate() {
                let expected = be.download(&one.sample(&be, 30).obs);
                assert_eq!(&obs[30 * p..30 * (p + 1)], &expected[..], "run {p}");
                // The ring kept steps 1 and 2 only: 100·p + 10 or + 20, plus the copy.
                assert!(expected.iter().all(|&x| x as usize / 100 == p && x as usize % 100 >= 10), "{expected:?}");
            }
        }
    }
}
