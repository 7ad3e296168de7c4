//! NumPy's default random generator, bit for bit: `np.random.default_rng(seed)`, that is
//! `Generator(PCG64(SeedSequence(seed)))`, as Gymnasium's `reset(seed=S)` makes its `np_random`.
//! An environment that draws from this stream as Gymnasium's does starts the same episode for
//! the same seed.
//!
//! Written from NumPy's documented algorithms (its `SeedSequence` entropy pool and hash, the
//! PCG64 XSL-RR generator of O'Neill's PCG family, the 53-bit doubles and Lemire's bounded
//! integers of `Generator.integers`) and checked against NumPy's own outputs
//! (`envs/tests/numpy_rng.rs`).

/// `np.random.SeedSequence(entropy)` for a non-negative integer entropy, no spawn key: its pool
/// of four 32-bit words.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SeedSequence {
    pool: [u32; POOL_SIZE],
}

const POOL_SIZE: usize = 4;
const INIT_A: u32 = 0x43b0_d7e5;
const MULT_A: u32 = 0x931e_8875;
const INIT_B: u32 = 0x8b51_f9dd;
const MULT_B: u32 = 0x58f3_8ded;
const MIX_MULT_L: u32 = 0xca01_f9dd;
const MIX_MULT_R: u32 = 0x4973_f715;
const XSHIFT: u32 = 16;

/// The hash NumPy's pool applies to each word it takes in, advancing `hash_const`.
fn hashmix(value: u32, hash_const: &mut u32) -> u32 {
    let mut v = value ^ *hash_const;
    *hash_const = hash_const.wrapping_mul(MULT_A);
    v = v.wrapping_mul(*hash_const);
    v ^ (v >> XSHIFT)
}

fn mix(x: u32, y: u32) -> u32 {
    let r = MIX_MULT_L.wrapping_mul(x).wrapping_sub(MIX_MULT_R.wrapping_mul(y));
    r ^ (r >> XSHIFT)
}

impl SeedSequence {
    /// The pool NumPy's `SeedSequence(entropy)` mixes from `entropy`'s 32-bit words, least
    /// significant first.
    pub fn new(entropy: u128) -> Self {
        let mut words = Vec::new();
        let mut rest = entropy;
        loop {
            words.push(rest as u32);
            rest >>= 32;
            if rest == 0 {
                break;
            }
        }
        let mut hash_const = INIT_A;
        let mut pool = [0u32; POOL_SIZE];
        for (i, slot) in pool.iter_mut().enumerate() {
            *slot = hashmix(words.get(i).copied().unwrap_or(0), &mut hash_const);
        }
        for src in 0..POOL_SIZE {
            for dst in 0..POOL_SIZE {
                if src != dst {
                    let h = hashmix(pool[src], &mut hash_const);
                    pool[dst] = mix(pool[dst], h);
                }
            }
        }
        for &word in words.iter().skip(POOL_SIZE) {
            for slot in pool.iter_mut() {
                let h = hashmix(word, &mut hash_const);
                *slot = mix(*slot, h);
            }
        }
        Self { pool }
    }

    /// `generate_state(n, np.uint32)`.
    pub fn generate_u32(&self, n: usize) -> Vec<u32> {
        let mut hash_const = INIT_B;
        (0..n)
            .map(|i| {
                let mut v = self.pool[i % POOL_SIZE] ^ hash_const;
                hash_const = hash_const.wrapping_mul(MULT_B);
                v = v.wrapping_mul(hash_const);
                v ^ (v >> XSHIFT)
            })
            .collect()
    }

    /// `generate_state(n, np.uint64)`: pairs of 32-bit words, the first the low half.
    pub fn generate_u64(&self, n: usize) -> Vec<u64> {
        self.generate_u32(2 * n).chunks(2).map(|w| w[0] as u64 | (w[1] as u64) << 32).collect()
    }
}

/// The 128-bit LCG multiplier of PCG64.
const PCG_MULT: u128 = 0x2360_ed05_1fc6_5da4_4385_df64_9fcc_f645;

/// `np.random.PCG64` with NumPy's `Generator` methods on top.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Pcg64 {
    state: u128,
    inc: u128,
    /// The upper half of the last 64-bit output, when a 32-bit draw left it (NumPy buffers it).
    half: Option<u32>,
}

impl Pcg64 {
    /// `np.random.default_rng(seed)`.
    pub fn from_seed(seed: u128) -> Self {
        Self::from_seed_sequence(&SeedSequence::new(seed))
    }

    /// `PCG64(seed_seq)`: 128-bit state and increment from four 64-bit words of the sequence.
    pub fn from_seed_sequence(seq: &SeedSequence) -> Self {
        let w = seq.generate_u64(4);
        let init_state = (w[0] as u128) << 64 | w[1] as u128;
        let init_seq = (w[2] as u128) << 64 | w[3] as u128;
        let mut rng = Self { state: 0, inc: (init_seq << 1) | 1, half: None };
        rng.step();
        rng.state = rng.state.wrapping_add(init_state);
        rng.step();
        rng
    }

    fn step(&mut self) {
        self.state = self.state.wrapping_mul(PCG_MULT).wrapping_add(self.inc);
    }

    /// The next 64 bits (XSL-RR output of the advanced state).
    pub fn next_u64(&mut self) -> u64 {
        self.step();
        let xored = (self.state >> 64) as u64 ^ self.state as u64;
        xored.rotate_right((self.state >> 122) as u32)
    }

    /// The next 32 bits: the low half of a fresh 64-bit output, then its high half.
    pub fn next_u32(&mut self) -> u32 {
        if let Some(h) = self.half.take() {
            return h;
        }
        let x = self.next_u64();
        self.half = Some((x >> 32) as u32);
        x as u32
    }

    /// `Generator.random()`: a double in [0, 1) from the top 53 bits.
    pub fn random(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / 9_007_199_254_740_992.0)
    }

    /// `Generator.uniform(low, high)`.
    pub fn uniform(&mut self, low: f64, high: f64) -> f64 {
        low + (high - low) * self.random()
    }

    /// `Generator.integers(low, high)` (high excluded, int64): Lemire's bounded draw, from
    /// 32-bit words when the range fits them.
    pub fn integers(&mut self, low: i64, high: i64) -> i64 {
        assert!(high > low, "integers needs low < high");
        let range = (high - low - 1) as u64;
        let offset = if range == 0 {
            0
        } else if range < u32::MAX as u64 {
            self.bounded(range, 32)
        } else if range == u32::MAX as u64 {
            self.next_u32() as u64
        } else if range == u64::MAX {
            self.next_u64()
        } else {
            self.bounded(range, 64)
        };
        low.wrapping_add(offset as i64)
    }

    /// A uniform integer in 0..=range by Lemire's method on `bits`-bit words (32 when the range
    /// fits them, as NumPy draws it, else 64): the high half of word × (range + 1), drawn again
    /// while the low half falls in the biased sliver.
    fn bounded(&mut self, range: u64, bits: u32) -> u64 {
        let (excl, mask) = (range as u128 + 1, (1u128 << bits) - 1);
        let mut draw = || if bits == 32 { self.next_u32() as u128 } else { self.next_u64() as u128 };
        let mut m = draw() * excl;
        if m & mask < excl {
            let threshold = (mask - range as u128) % excl;
            while m & mask < threshold {
                m = draw() * excl;
            }
        }
        (m >> bits) as u64
    }
}
