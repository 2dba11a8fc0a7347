//! Branch-free elementary functions for the inference paths, written so that the compiler
//! can vectorise them over a block of units: `e^y` for `y ≤ 0`, `ln(1 + e)` for
//! `e ∈ [0, 1]` and `tanh`, each within a few units in the last place of the library
//! functions (tested).

const MAGIC: f64 = 6_755_399_441_055_744.0; // 1.5 · 2⁵², for round-to-nearest by addition
const LN2_HI: f64 = 0.693_147_180_369_123_8; // ln 2 rounded to 32 significant bits
const LN2_LO: f64 = 1.908_214_929_270_587_7e-10; // ln 2 − LN2_HI

/// Arithmetic of one [`exp_non_positive`] by [`crate::FlopCount`]'s convention: `k` 2, `n` 1,
/// `r` 4, the degree-12 polynomial 24, the scaling by `2ⁿ` 1.
pub const EXP_FLOPS: u64 = 32;

/// Arithmetic of one [`ln_1p_unit`]: `2 + e` and the division, `z²`, the degree-16
/// polynomial in `z²` (32), `2 z p` (2).
pub const LN_1P_FLOPS: u64 = 37;

/// `e^y` for `y ∈ [−708, 0]`: `y = n ln 2 + r` with `|r| ≤ ln 2 / 2`, `e^r` by its Taylor
/// polynomial of degree 12 (truncation below 2e-16), `2ⁿ` assembled from the exponent bits.
/// Outside that range the result is meaningless: callers clamp.
#[inline(always)]
pub fn exp_non_positive(y: f64) -> f64 {
    let k = y * std::f64::consts::LOG2_E + MAGIC;
    let n = k - MAGIC;
    let r = (y - n * LN2_HI) - n * LN2_LO;
    let mut p = 1.0 / 479_001_600.0;
    for d in [
        39_916_800.0,
        3_628_800.0,
        362_880.0,
        40_320.0,
        5_040.0,
        720.0,
        120.0,
        24.0,
        6.0,
        2.0,
        1.0,
        1.0,
    ] {
        p = p * r + 1.0 / d;
    }
    // k's bits minus MAGIC's bits is n (both lie in [2⁵², 2⁵³), where the spacing is 1).
    let n_bits = k.to_bits().wrapping_sub(MAGIC.to_bits());
    p * f64::from_bits(n_bits.wrapping_add(1023) << 52)
}

/// Arithmetic of one [`tanh`]: `e^y` ([`EXP_FLOPS`]), then `−2|x|`, `1 − e`, `1 + e` and
/// the division.
pub const TANH_FLOPS: u64 = EXP_FLOPS + 4;

/// `tanh(x)` with an absolute error below `1e-15` for every finite `x`. A NaN input gives ±1,
/// not NaN: callers validate their inputs (the models reject non-finite states).
#[inline(always)]
pub fn tanh(x: f64) -> f64 {
    let a = x.abs().min(20.0);
    let e = exp_non_positive(-2.0 * a);
    ((1.0 - e) / (1.0 + e)).copysign(x)
}

/// `ln(1 + e)` for `e ∈ [0, 1]`: `2 atanh(z)` with `z = e / (2 + e) ∈ [0, 1/3]`, the series
/// `2z Σ z^{2k} / (2k + 1)` to `k = 16` (truncation below 2e-17 relative).
#[inline(always)]
pub fn ln_1p_unit(e: f64) -> f64 {
    let z = e / (2.0 + e);
    let w = z * z;
    let mut p = 1.0 / 33.0;
    for k in (0..16).rev() {
        p = p * w + 1.0 / (2 * k + 1) as f64;
    }
    2.0 * z * p
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tanh_matches_std_tanh_on_a_dense_range() {
        let mut worst: f64 = 0.0;
        for i in -400_000..=400_000 {
            let x = i as f64 * 1e-4;
            worst = worst.max((tanh(x) - x.tanh()).abs());
        }
        assert!(worst < 1e-15, "worst abs error {worst}");
        assert_eq!(tanh(0.0), 0.0);
        assert_eq!(tanh(1e300), 1.0);
        assert_eq!(tanh(f64::NEG_INFINITY), -1.0);
        assert_eq!(tanh(f64::NAN).abs(), 1.0);
    }

    #[test]
    fn match_the_library_functions() {
        let (mut exp_rel, mut ln_rel): (f64, f64) = (0.0, 0.0);
        for i in 0..=700_000 {
            let y = -(i as f64) * 1e-3;
            exp_rel = exp_rel.max((exp_non_positive(y) / y.exp() - 1.0).abs());
        }
        for i in 0..=1_000_000 {
            let e = i as f64 * 1e-6;
            let exact = e.ln_1p();
            if e > 0.0 {
                ln_rel = ln_rel.max((ln_1p_unit(e) / exact - 1.0).abs());
            }
        }
        assert!(exp_rel < 1e-15, "e^y: worst relative error {exp_rel:e}");
        assert!(ln_rel < 1e-15, "ln(1 + e): worst relative error {ln_rel:e}");
        assert_eq!(exp_non_positive(0.0), 1.0);
        assert_eq!(ln_1p_unit(0.0), 0.0);
        for tiny in [1e-300, 1e-20, 3e-9] {
            assert!((ln_1p_unit(tiny) / tiny.ln_1p() - 1.0).abs() < 1e-15);
        }
    }
}
