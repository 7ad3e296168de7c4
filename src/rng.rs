//! Counter-based random numbers: Philox4x32-10 keyed by `(seed, stream)`, indexed by position.
//!
//! Every random number the trainer draws (initial weights, action noise, replay indices, skill
//! choices) is a pure function of `(seed, stream, position)`, so a backend can draw any of them in
//! any order, on any thread or device, and get the same value. The GPU backend's WGSL carries the
//! same function.

/// Streams keep the uses of randomness apart; a stream is part of the key.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum Stream {
    /// Initial network weights.
    Init = 1,
    /// Exploration noise of the actor during rollouts.
    RolloutNoise = 2,
    /// Reparameterisation noise inside gradient updates.
    UpdateNoise = 3,
    /// Replay indices of gradient updates.
    Replay = 4,
    /// The skill of each episode.
    Skill = 5,
    /// Sampled actions of every skill for the Diverse2 metric under reference rules.
    Diverse2Noise = 6,
}

/// The key of one stream of one run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RngKey {
    /// The run's seed.
    pub seed: u64,
    /// Which use of randomness.
    pub stream: Stream,
}

impl RngKey {
    /// The key of `stream` for `seed`.
    pub fn new(seed: u64, stream: Stream) -> Self {
        Self { seed, stream }
    }

    /// The same stream for every run of the runs of `--runs`, seeds `self.seed + p`.
    pub fn axis(self) -> AxisKey {
        AxisKey { seeds: Seeds::From(self.seed), stream: self.stream }
    }
}

/// The seed of each run on a run axis.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Seeds {
    /// Run p's seed is `first + p` (the runs of `--runs`).
    From(u64),
    /// Run p's seed is the p-th (the runs of a grid, which may share seeds and skip some).
    Each(std::sync::Arc<[u64]>),
}

impl Seeds {
    /// The seeds of `seeds`' runs, in run order: `From` when they count up from the first.
    pub fn of(seeds: &[u64]) -> Self {
        let first = seeds.first().copied().unwrap_or(0);
        if seeds.iter().enumerate().all(|(p, &s)| s == first.wrapping_add(p as u64)) {
            Self::From(first)
        } else {
            Self::Each(seeds.into())
        }
    }

    /// Run p's seed.
    pub fn run(&self, p: usize) -> u64 {
        match self {
            Self::From(first) => first.wrapping_add(p as u64),
            Self::Each(seeds) => seeds[p],
        }
    }

    /// The seeds of the first `runs` runs.
    pub fn first_n(&self, runs: usize) -> Vec<u64> {
        (0..runs).map(|p| self.run(p)).collect()
    }
}

/// The key of one stream for every run of a run axis: run p draws what a one-run agent of its
/// own seed would.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct AxisKey {
    /// Each run's seed.
    pub seeds: Seeds,
    /// Which use of randomness.
    pub stream: Stream,
}

impl AxisKey {
    /// The key of `stream` for runs of `seeds`.
    pub fn new(seeds: Seeds, stream: Stream) -> Self {
        Self { seeds, stream }
    }

    /// Run p's key.
    pub fn run(&self, p: usize) -> RngKey {
        RngKey::new(self.seeds.run(p), self.stream)
    }
}

const M0: u32 = 0xD251_1F53;
const M1: u32 = 0xCD9E_8D57;
const W0: u32 = 0x9E37_79B9;
const W1: u32 = 0xBB67_AE85;

/// Philox4x32 with 10 rounds (Salmon et al., "Parallel random numbers: as easy as 1, 2, 3").
pub fn philox4x32(counter: [u32; 4], key: [u32; 2]) -> [u32; 4] {
    let (mut c, mut k) = (counter, key);
    for _ in 0..10 {
        let p0 = (M0 as u64) * (c[0] as u64);
        let p1 = (M1 as u64) * (c[2] as u64);
        c = [((p1 >> 32) as u32) ^ c[1] ^ k[0], p1 as u32, ((p0 >> 32) as u32) ^ c[3] ^ k[1], p0 as u32];
        k = [k[0].wrapping_add(W0), k[1].wrapping_add(W1)];
    }
    c
}

/// The four 32-bit words of block `block` of `key`'s stream.
pub fn block(key: RngKey, block: u64) -> [u32; 4] {
    let counter = [block as u32, (block >> 32) as u32, key.stream as u32, 0];
    philox4x32(counter, [key.seed as u32, (key.seed >> 32) as u32])
}

/// Word `position` of the stream (four words per block).
pub fn word(key: RngKey, position: u64) -> u32 {
    block(key, position / 4)[(position % 4) as usize]
}

/// A uniform number in `[0, 1)` with 24 random bits (exact in f32).
pub fn uniform(key: RngKey, position: u64) -> f32 {
    (word(key, position) >> 8) as f32 * (1.0 / 16_777_216.0)
}

/// A uniform integer in `[0, upper)` (multiply-shift; bias below 2^-32 · upper).
pub fn below(key: RngKey, position: u64, upper: u32) -> u32 {
    ((word(key, position) as u64 * upper as u64) >> 32) as u32
}

/// How a replay batch's rows are drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RowDraw {
    /// Each row independently and uniformly: a batch may hold a row twice.
    WithReplacement,
    /// No row twice in one batch, as Python's `random.sample` draws (the published code).
    WithoutReplacement,
}

/// Row `i` of a batch of distinct rows in `[0, upper)` whose first draw is at `position` of
/// `key`'s stream: the image of `i` under a pseudo-random permutation of `[0, upper)` keyed by
/// the stream and the batch's position (an eight-round Feistel network on the smallest even
/// number of bits that holds `upper`, walked along its cycle until it lands below `upper`), so
/// the rows of one batch never repeat and every row is a pure function of its index. Needs
/// `i < upper`.
pub fn distinct_below(key: RngKey, position: u64, i: u32, upper: u32) -> u32 {
    debug_assert!(i < upper);
    let bits = (32 - upper.saturating_sub(1).leading_zeros()).max(2).next_multiple_of(2);
    let half = bits / 2;
    let mask = (1u32 << half) - 1;
    let seed = [key.seed as u32, (key.seed >> 32) as u32];
    let mut x = i;
    loop {
        let (mut left, mut right) = (x >> half, x & mask);
        for round in 0..FEISTEL_ROUNDS {
            let counter = [right, position as u32, (position >> 32) as u32, key.stream as u32 | ((round + 1) << 16)];
            let f = philox4x32(counter, seed)[0] & mask;
            (left, right) = (right, left ^ f);
        }
        x = (left << half) | right;
        if x < upper {
            return x;
        }
    }
}

/// Rounds of [`distinct_below`]'s Feistel network. Four make a pseudo-random permutation of a
/// pseudo-random round function (Luby and Rackoff) on wide halves; on the few bits of a small
/// buffer more are needed for every row to be drawn as often (four left the first rows of ten
/// drawn 10 % more often than the last).
const FEISTEL_ROUNDS: u32 = 8;

/// A standard normal number: Box–Muller on the first two words of block `position / 2`, cosine
/// branch for even positions and sine branch for odd ones.
pub fn normal(key: RngKey, position: u64) -> f32 {
    let (r, theta) = box_muller(key, position / 2);
    if position.is_multiple_of(2) {
        r * theta.cos()
    } else {
        r * theta.sin()
    }
}

/// `normal(key, start + i)` into each `out[i]`, both numbers of a block from one draw of it (a
/// block's even and odd positions share its words, its logarithm and its square root).
pub fn normals_into(key: RngKey, start: u64, out: &mut [f32]) {
    let (mut position, mut rest) = (start, out);
    if !position.is_multiple_of(2) {
        let Some((first, after)) = rest.split_first_mut() else { return };
        *first = normal(key, position);
        (position, rest) = (position + 1, after);
    }
    let mut pairs = rest.chunks_exact_mut(2);
    for pair in &mut pairs {
        let (r, theta) = box_muller(key, position / 2);
        (pair[0], pair[1]) = (r * theta.cos(), r * theta.sin());
        position += 2;
    }
    if let [last] = pairs.into_remainder() {
        *last = normal(key, position);
    }
}

/// Block `b`'s Box–Muller radius and angle, shared by its two normal numbers: r·cos θ at the even
/// position, r·sin θ at the odd one (a single number computes only its own branch).
fn box_muller(key: RngKey, b: u64) -> (f32, f32) {
    let w = block(key, b);
    // u1 in (0, 1] so its logarithm is finite.
    let u1 = ((w[0] >> 8) as f32 + 1.0) * (1.0 / 16_777_216.0);
    let u2 = (w[1] >> 8) as f32 * (1.0 / 16_777_216.0);
    let r = (-2.0 * u1.ln()).sqrt();
    let theta = std::f32::consts::TAU * u2;
    (r, theta)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn philox_matches_the_published_known_answers() {
        // Known-answer vectors of Random123's kat_vectors for philox4x32_10.
        assert_eq!(philox4x32([0, 0, 0, 0], [0, 0]), [0x6627_e8d5, 0xe169_c58d, 0xbc57_ac4c, 0x9b00_dbd8]);
        assert_eq!(philox4x32([u32::MAX; 4], [u32::MAX; 2]), [0x408f_276d, 0x41c8_3b0e, 0xa20b_c7c6, 0x6d54_51fd]);
        assert_eq!(
            philox4x32([0x243f_6a88, 0x85a3_08d3, 0x1319_8a2e, 0x0370_7344], [0xa409_3822, 0x299f_31d0]),
            [0xd16c_fe09, 0x94fd_cceb, 0x5001_e420, 0x2412_6ea1]
        );
    }

    #[test]
    fn streams_and_seeds_differ_and_positions_repeat() {
        let a = RngKey::new(1, Stream::Replay);
        let b = RngKey::new(1, Stream::Skill);
        let c = RngKey::new(2, Stream::Replay);
        assert_eq!(word(a, 17), word(a, 17));
        assert_ne!(word(a, 17), word(b, 17));
        assert_ne!(word(a, 17), word(c, 17));
    }

    #[test]
    fn a_seed_list_that_counts_up_is_the_runs_of_one_seed() {
        assert_eq!(Seeds::of(&[4, 5, 6]), Seeds::From(4));
        let grid = Seeds::of(&[0, 1, 0, 1]);
        assert_eq!(grid.first_n(4), vec![0, 1, 0, 1]);
        assert_eq!(Seeds::From(u64::MAX).run(1), 0);
    }

    #[test]
    fn distinct_rows_never_repeat_in_a_batch_and_cover_the_rows_evenly() {
        let key = RngKey::new(3, Stream::Replay);
        for upper in [1u32, 2, 3, 5, 17, 256, 1000, 65_537] {
            let count = upper.min(256);
            let rows: Vec<u32> = (0..count).map(|i| distinct_below(key, 77, i, upper)).collect();
            let mut sorted = rows.clone();
            sorted.sort_unstable();
            sorted.dedup();
            assert_eq!(sorted.len(), count as usize, "upper {upper}: a row twice in {rows:?}");
            assert!(rows.iter().all(|&r| r < upper));
        }
        // Over many batches of 4 rows among 10, every row is drawn about as often.
        let mut counts = [0usize; 10];
        for b in 0..20_000u64 {
            for i in 0..4 {
                counts[distinct_below(key, b * 4, i, 10) as usize] += 1;
            }
        }
        assert!(counts.iter().all(|&c| (7_600..8_400).contains(&c)), "{counts:?}");
        // Another batch position is another permutation.
        let a: Vec<u32> = (0..8).map(|i| distinct_below(key, 0, i, 1000)).collect();
        let b: Vec<u32> = (0..8).map(|i| distinct_below(key, 8, i, 1000)).collect();
        assert_ne!(a, b);
    }

    /// Filling a run of positions draws each block once for its two numbers: each must be the
    /// number `normal` gives at its position, to the bit, from an even or an odd start and for
    /// runs that end on either.
    #[test]
    fn a_run_of_normals_is_the_normal_at_each_position() {
        let key = RngKey::new(5, Stream::UpdateNoise);
        for start in [0u64, 1, 2, 7, 1 << 40] {
            for len in 0..6 {
                let mut out = vec![f32::NAN; len];
                normals_into(key, start, &mut out);
                for (i, x) in out.iter().enumerate() {
                    let want = normal(key, start + i as u64);
                    assert_eq!(x.to_bits(), want.to_bits(), "start {start}, length {len}, at {i}: {x} against {want}");
                }
            }
        }
    }

    #[test]
    fn normals_have_unit_moments_and_uniforms_fill_the_range() {
        let key = RngKey::new(9, Stream::UpdateNoise);
        let n = 200_000;
        let xs: Vec<f64> = (0..n).map(|i| normal(key, i) as f64).collect();
        let mean = xs.iter().sum::<f64>() / n as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64;
        let kurt = xs.iter().map(|x| (x - mean).powi(4)).sum::<f64>() / n as f64 / var.powi(2);
        assert!(mean.abs() < 0.01, "mean {mean}");
        assert!((var - 1.0).abs() < 0.01, "variance {var}");
        assert!((kurt - 3.0).abs() < 0.05, "kurtosis {kurt}");
        let mut counts = [0usize; 10];
        for i in 0..100_000 {
            counts[below(key, i, 10) as usize] += 1;
            let u = uniform(key, i);
            assert!((0.0..1.0).contains(&u));
        }
        assert!(counts.iter().all(|&c| (9_400..10_600).contains(&c)), "{counts:?}");
    }
}
