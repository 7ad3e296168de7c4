//! Skill schedules: when to add skills, as pure functions of the finished rounds' records.
//!
//! A [`Schedule`] is fed each round's [`RoundRecord`] in order and answers whether to add skills
//! now. It never reads the clock, the networks or the environment. Rules are those of
//! DESIGN.md §5, under the paper's text (`Rules::Paper`) or the published code
//! (`Rules::Reference`).

use crate::config::{Method, Rules, TrainConfig};

/// What the schedule sees of one finished round.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RoundRecord {
    /// The round's number, counted from 1 over all copies.
    pub episode: usize,
    /// The episode's environment return.
    pub env_return: f64,
    /// The Diverse1 metric of the episode.
    pub diverse1: f64,
    /// The Diverse2 metric of the episode.
    pub diverse2: f64,
}

/// The settings of a schedule (taken from [`TrainConfig`]).
#[derive(Debug, Clone, PartialEq)]
pub struct ScheduleConfig {
    /// Which signal.
    pub method: Method,
    /// Whose reading of the rules.
    pub rules: Rules,
    /// n at the start (n0, or `--skills` for the baseline).
    pub start: usize,
    /// k, skills added per increment.
    pub increment: usize,
    /// n never exceeds this.
    pub max: usize,
    /// R, rounds after an increment before the next check.
    pub min_rounds: f64,
    /// R_mult, R's growth per increment.
    pub min_rounds_mult: f64,
    /// j, the naive method's interval.
    pub interval: usize,
    /// w, the diverse methods' window.
    pub window: usize,
    /// The diverse methods' threshold.
    pub threshold: f64,
}

impl ScheduleConfig {
    /// The schedule settings of a training config.
    pub fn from_train(cfg: &TrainConfig) -> Self {
        Self {
            method: cfg.method,
            rules: cfg.rules,
            start: cfg.initial_skills(),
            increment: cfg.skill_increment,
            max: cfg.max_skills,
            min_rounds: cfg.min_rounds as f64,
            min_rounds_mult: cfg.min_rounds_mult,
            interval: cfg.interval,
            window: cfg.window(),
            threshold: cfg.threshold(),
        }
    }
}

/// An increment the schedule made.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Increment {
    /// The round after which skills were added.
    pub episode: usize,
    /// n before.
    pub from: usize,
    /// n after.
    pub to: usize,
}

/// The state of a schedule between rounds.
#[derive(Debug, Clone)]
pub struct Schedule {
    cfg: ScheduleConfig,
    n: usize,
    min_rounds: f64,
    last_increment: usize,
    best_return: f64,
    last_improvement: usize,
    history: Vec<f64>,
}

impl Schedule {
    /// A schedule at its start: n = `cfg.start`, no rounds seen.
    pub fn new(cfg: ScheduleConfig) -> Self {
        Self {
            n: cfg.start.min(cfg.max),
            min_rounds: cfg.min_rounds,
            last_increment: 0,
            best_return: f64::NEG_INFINITY,
            last_improvement: 0,
            history: Vec::new(),
            cfg,
        }
    }

    /// The number of active skills.
    pub fn n(&self) -> usize {
        self.n
    }

    /// R in force now.
    pub fn min_rounds(&self) -> f64 {
        self.min_rounds
    }

    /// Feed one finished round; returns the increment when skills are added now.
    pub fn observe(&mut self, rec: &RoundRecord) -> Option<Increment> {
        let e = rec.episode;
        // Signals are tracked every round, whether or not a check is allowed.
        let new_best = rec.env_return > self.best_return;
        if new_best {
            self.best_return = rec.env_return;
            self.last_improvement = e;
        }
        match self.cfg.method {
            Method::Diverse1 => self.history.push(rec.diverse1),
            Method::Diverse2 => self.history.push(rec.diverse2),
            _ => {}
        }
        // The decaying increment: a check only R rounds after the last increment.
        if self.cfg.method == Method::Baseline
            || self.n >= self.cfg.max
            || ((e - self.last_increment) as f64) < self.min_rounds
        {
            return None;
        }
        let add = match (self.cfg.method, self.cfg.rules) {
            (Method::Baseline, _) => false,
            (Method::Naive, Rules::Paper) => e.is_multiple_of(self.cfg.interval),
            (Method::Naive, Rules::Reference) => (e + 1).is_multiple_of(self.cfg.interval),
            (Method::Envinformed, Rules::Paper) => new_best,
            (Method::Envinformed, Rules::Reference) => (e - self.last_improvement) as f64 >= self.min_rounds,
            (Method::Diverse1 | Method::Diverse2, rules) => self.window_test(rules),
        };
        if !add {
            return None;
        }
        let from = self.n;
        self.n = (self.n + self.cfg.increment).min(self.cfg.max);
        self.last_increment = e;
        self.min_rounds *= self.cfg.min_rounds_mult;
        self.history.clear();
        Some(Increment { episode: e, from, to: self.n })
    }

    /// Compare the mean of the last w metrics (m2) with that of the w before them (m1).
    fn window_test(&self, rules: Rules) -> bool {
        let w = self.cfg.window;
        let h = &self.history;
        if h.len() <= 2 * w {
            return false;
        }
        let mean = |s: &[f64]| s.iter().sum::<f64>() / s.len() as f64;
        let m2 = mean(&h[h.len() - w..]);
        let m1 = mean(&h[h.len() - 2 * w..h.len() - w]);
        if m1 == 0.0 {
            return false;
        }
        let t = self.cfg.threshold;
        match (self.cfg.method, rules) {
            // Diverse1: the pseudo-reward rose by at least the threshold.
            (Method::Diverse1, Rules::Paper) => (m2 - m1) / m1.abs() >= t,
            // The published code divides by m1 itself and tests strictly.
            (Method::Diverse1, Rules::Reference) => (m2 - m1) / m1 > t,
            // Diverse2: the spread's decrease has slowed to less than the threshold.
            (Method::Diverse2, Rules::Paper) => (m2 - m1) / m1.abs() > -t,
            // The published code adds skills when the spread fell by more than the threshold.
            (Method::Diverse2, Rules::Reference) => (m2 - m1) / m1 < -t,
            _ => false,
        }
    }
}
