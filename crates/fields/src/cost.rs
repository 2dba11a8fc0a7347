//! Counted floating-point work of a hot path, for a cost model that sets measured times
//! against what the arithmetic alone would take at the machine's peak.

use std::ops::{Add, Mul};

/// Floating-point work of one call of a code path, counted from its loops (not measured, not
/// estimated from a profile). Convention: an addition, subtraction, multiplication or
/// division counts 1, a multiply-accumulate 2; comparisons, absolute values, sign copies and
/// bit manipulations count 0. Library functions whose cost is neither one operation nor fixed
/// (`exp`, `ln_1p`) are counted apart, as calls.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct FlopCount {
    /// Arithmetic operations.
    pub arithmetic: u64,
    /// Calls of library functions (not included in `arithmetic`).
    pub library_calls: u64,
}

impl FlopCount {
    /// Only arithmetic.
    pub const fn arithmetic(n: u64) -> Self {
        Self {
            arithmetic: n,
            library_calls: 0,
        }
    }

    /// The arithmetic rate, in GFLOP/s, of a call that takes `micros` µs (library calls not
    /// counted: a lower bound on the work done).
    pub fn gflops_at(&self, micros: f64) -> f64 {
        self.arithmetic as f64 / (micros * 1e3)
    }
}

impl Add for FlopCount {
    type Output = Self;
    fn add(self, o: Self) -> Self {
        Self {
            arithmetic: self.arithmetic + o.arithmetic,
            library_calls: self.library_calls + o.library_calls,
        }
    }
}

impl Mul<u64> for FlopCount {
    type Output = Self;
    fn mul(self, n: u64) -> Self {
        Self {
            arithmetic: self.arithmetic * n,
            library_calls: self.library_calls * n,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sums_scale_and_rates() {
        let a = FlopCount {
            arithmetic: 10,
            library_calls: 2,
        };
        let b = FlopCount::arithmetic(5);
        assert_eq!(
            (a + b) * 3,
            FlopCount {
                arithmetic: 45,
                library_calls: 6
            }
        );
        // 2000 operations in 1 µs: 2 GFLOP/s.
        assert!((FlopCount::arithmetic(2000).gflops_at(1.0) - 2.0).abs() < 1e-12);
    }
}
