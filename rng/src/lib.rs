//! The one seeded random stream of bomp's geometry: SplitMix64 (Steele, Lea & Flood 2014).
//!
//! Scene generation, perception's RANSAC, RRT*, the learned start's initialization, the numerical
//! IK's restarts (`bomp-robots`) and the solvers' planner-shaped test QPs (`bomp-solvers`) all draw
//! from it, so a seed names the same numbers everywhere. It is its own tiny crate because those
//! crates are independent leaves of the workspace (none depends on another), and it is written here
//! (a dozen lines) rather than taken from `rand`: the streams of generated scenes are part of the
//! benchmark's definition and must not move with another crate's sampling algorithms.
//!
//! ```
//! use bomp_rng::SplitMix64;
//! let mut a = SplitMix64(7);
//! let mut b = SplitMix64(7);
//! assert_eq!(a.next_u64(), b.next_u64()); // a seed names one stream
//! let x = a.uniform(-1.0, 1.0);
//! assert!((-1.0..1.0).contains(&x));
//! ```

/// A deterministic random stream (SplitMix64; Steele, Lea & Flood 2014).
#[derive(Clone, Debug)]
pub struct SplitMix64(pub u64);

impl SplitMix64 {
    /// Next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in `[0, 1)`.
    pub fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
    /// Uniform in `[lo, hi)` (`lo` when `hi ≤ lo`).
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        if hi <= lo {
            return lo;
        }
        lo + (hi - lo) * self.next_f64()
    }
    /// Uniform integer in `[lo, hi]` (`lo` when `hi ≤ lo`).
    pub fn range_inclusive(&mut self, lo: usize, hi: usize) -> usize {
        if hi <= lo {
            return lo;
        }
        lo + (self.next_u64() % (hi - lo + 1) as u64) as usize
    }
    /// Uniform integer in `[0, n)` (0 when `n` is 0).
    pub fn below(&mut self, n: usize) -> usize {
        if n == 0 {
            return 0;
        }
        (self.next_u64() % n as u64) as usize
    }
    /// A rotation uniform on SO(3) (Shoemake's method; feature `rotation`).
    #[cfg(feature = "rotation")]
    pub fn rotation(&mut self) -> nalgebra::UnitQuaternion<f64> {
        use nalgebra::{Quaternion, UnitQuaternion};
        let (u1, u2, u3) = (self.next_f64(), self.next_f64(), self.next_f64());
        let (a, b) = ((1.0 - u1).sqrt(), u1.sqrt());
        let tau = std::f64::consts::TAU;
        UnitQuaternion::from_quaternion(Quaternion::new(
            b * (tau * u3).cos(),
            a * (tau * u2).sin(),
            a * (tau * u2).cos(),
            b * (tau * u3).sin(),
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::SplitMix64;

    /// The stream is pinned: generated scenes (and so the benchmark) depend on every bit of it.
    /// The reference values are SplitMix64's published first outputs for seed 0.
    #[test]
    fn the_stream_is_splitmix64() {
        let mut rng = SplitMix64(0);
        assert_eq!(rng.next_u64(), 0xE220_A839_7B1D_CDAF);
        assert_eq!(rng.next_u64(), 0x6E78_9E6A_A1B9_65F4);
        assert_eq!(rng.next_u64(), 0x06C4_5D18_8009_454F);
    }

    #[test]
    fn ranges_hold_their_bounds() {
        let mut rng = SplitMix64(42);
        for _ in 0..10_000 {
            let x = rng.uniform(-0.5, 2.0);
            assert!((-0.5..2.0).contains(&x));
            assert!(rng.range_inclusive(3, 5) <= 5 && rng.range_inclusive(3, 5) >= 3);
            assert!(rng.below(7) < 7);
        }
        assert_eq!(rng.uniform(1.0, 1.0), 1.0);
        assert_eq!(rng.below(0), 0);
        assert_eq!(rng.range_inclusive(4, 2), 4);
    }
}
