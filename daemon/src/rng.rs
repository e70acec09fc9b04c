//! The workspace's one pseudo-random generator: SplitMix64, the generator of the anchor
//! problem (../shared/reference/NOTES.md §4.1). Deterministic and seeded, for the benchmark
//! problems, the property tests, the collision-matrix sampling, the simulator's sensor noise
//! and `hikctl sim`. No state beyond one `u64`; allocates nothing.

/// SplitMix64 (all arithmetic mod 2⁶⁴), the generator of the anchor problem.
#[derive(Debug, Clone)]
pub struct SplitMix64(u64);

impl SplitMix64 {
    /// A generator with `seed`.
    pub fn new(seed: u64) -> Self {
        Self(seed)
    }

    /// Next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1): `(next >> 11)·2⁻⁵³`.
    pub fn u(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / 9_007_199_254_740_992.0)
    }

    /// Uniform in [a, b).
    pub fn uniform(&mut self, a: f64, b: f64) -> f64 {
        a + (b - a) * self.u()
    }
}

#[cfg(test)]
mod tests {
    use super::SplitMix64;

    #[test]
    fn the_first_draws_are_splitmix64s_published_sequence() {
        // Seed 1234567: the first outputs of the reference implementation (Vigna, splitmix64.c).
        let mut r = SplitMix64::new(1_234_567);
        assert_eq!(r.next_u64(), 6_457_827_717_110_365_317);
        assert_eq!(r.next_u64(), 3_203_168_211_198_807_973);
    }
}
