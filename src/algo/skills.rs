//! The skills in play when an update runs: how many are active, the softmax's width, and the
//! prior's −log p(z) that the pseudo-reward adds.

use crate::backend::Backend;

/// The skills in play when an update runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SkillCount {
    /// n, the active skills: p(z) = 1/n.
    pub active: usize,
    /// How many discriminator outputs the softmax runs over (n under paper rules,
    /// `max_skills` under reference rules).
    pub softmax: usize,
    /// The pseudo-reward subtracts `log(p(z) + 1e-6)` as the published code does, instead of
    /// `log p(z)` (reference rules).
    pub prior_eps: bool,
}

/// The ε of the published code's `log(p(z) + ε)`.
pub const PRIOR_EPS: f64 = 1e-6;

impl SkillCount {
    /// `active` skills with a softmax over `softmax` outputs and the exact log p(z).
    pub fn new(active: usize, softmax: usize) -> Self {
        Self { active, softmax, prior_eps: false }
    }

    /// −log p(z) as the pseudo-reward adds it: ln n, or −ln(1/n + ε) with [`PRIOR_EPS`].
    pub fn neg_log_p(&self) -> f64 {
        let n = self.active as f64;
        if self.prior_eps {
            -(1.0 / n + PRIOR_EPS).ln()
        } else {
            n.ln()
        }
    }

    /// The same count for each of `runs` runs, on `be`'s device.
    pub fn for_runs<B: Backend>(self, be: &B, runs: usize) -> Skills<B::Tensor> {
        Skills::new(be, vec![self; runs])
    }
}

/// The skills in play in each of P runs, as the host and the device read them.
pub struct Skills<T> {
    /// Run p's count.
    pub counts: Vec<SkillCount>,
    /// `[P, 1, 2]`: each run's softmax width and −log p(z) (ln n), which the backend's softmax
    /// reads.
    pub table: T,
}

impl<T> Skills<T> {
    /// `counts` (one per run) uploaded to `be`. Panics on a count with no active skill or with
    /// a softmax narrower than the active skills (the trainer's schedules never make one).
    pub fn new<B: Backend<Tensor = T>>(be: &B, counts: Vec<SkillCount>) -> Self {
        assert!(counts.iter().all(|c| c.active >= 1 && c.softmax >= c.active), "skill counts {counts:?}");
        // ln n in f32 arithmetic; −ln(1/n + ε) from f64.
        let neg_log_p = |c: &SkillCount| if c.prior_eps { c.neg_log_p() as f32 } else { (c.active as f32).ln() };
        let table: Vec<f32> = counts.iter().flat_map(|c| [c.softmax as f32, neg_log_p(c)]).collect();
        let table = be.upload(&table, [counts.len(), 1, 2]);
        Self { counts, table }
    }
}
