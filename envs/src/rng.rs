/// SplitMix64: a small, fast generator for environment resets (start states, noise).
///
/// Each reset is seeded on its own, so an episode's start does not depend on what ran before.
#[derive(Debug, Clone)]
pub struct SplitMix64(u64);

impl SplitMix64 {
    /// A generator started at `seed`.
    pub fn new(seed: u64) -> Self {
        Self(seed)
    }
    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// A uniform number in `[low, high)` with 53 random bits.
    pub fn uniform(&mut self, low: f64, high: f64) -> f64 {
        let unit = (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
        low + (high - low) * unit
    }
    /// A standard normal number (Box–Muller on two uniforms).
    pub fn normal(&mut self) -> f64 {
        let u = 1.0 - self.uniform(0.0, 1.0);
        let v = self.uniform(0.0, 1.0);
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    }
    /// Mix several words into one seed (for per-copy, per-episode reset seeds).
    pub fn mix(words: &[u64]) -> u64 {
        let mut g = SplitMix64::new(0x5EED);
        let mut h = 0u64;
        for &w in words {
            g.0 ^= w.wrapping_add(h);
            h = g.next_u64();
        }
        h
    }
}
