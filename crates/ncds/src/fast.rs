//! The branch-free `tanh` of the inference path (shared with the other models, in
//! `fields::fast`) and its f32 copy for training.

pub use fields::fast::{TANH_FLOPS, tanh};

/// `tanh(x)` in f32 for training (the activations are f32 there): `e^{−2|x|}` from a degree-7
/// polynomial of `e^r − 1` after `y = n ln 2 + r`, assembled as `2ⁿ(e^r − 1) + (2ⁿ − 1)` so small
/// arguments lose nothing to cancellation, then `tanh|x| = −(e^y − 1)/(2 + (e^y − 1))`. Absolute
/// error below `3e-7`, relative error below `1e-6` (tested); a NaN input gives ±1.
#[inline(always)]
pub fn tanh_f32(x: f32) -> f32 {
    const MAGIC32: f32 = 12_582_912.0; // 1.5 · 2²³
    const LN2_HI32: f32 = 0.693_145_75; // ln 2 rounded to 16 significant bits
    const LN2_LO32: f32 = 1.428_606_8e-6; // ln 2 − LN2_HI32
    let y = -2.0 * x.abs().min(9.0);
    let k = y * std::f32::consts::LOG2_E + MAGIC32;
    let n = k - MAGIC32;
    let r = (y - n * LN2_HI32) - n * LN2_LO32;
    // e^r − 1 = r (1 + r/2 + r²/6 + … + r⁶/5040), Horner from the highest term.
    let mut q = 1.0 / 5040.0;
    for d in [720.0, 120.0, 24.0, 6.0, 2.0, 1.0] {
        q = q * r + 1.0 / d;
    }
    let n_bits = k.to_bits().wrapping_sub(MAGIC32.to_bits());
    let scale = f32::from_bits(n_bits.wrapping_add(127) << 23);
    let em1 = scale * (r * q) + (scale - 1.0);
    (-em1 / (2.0 + em1)).copysign(x)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn f32_version_matches_std_tanh() {
        let (mut abs, mut rel): (f64, f64) = (0.0, 0.0);
        for i in -200_000..=200_000 {
            let x = i as f32 * 1e-4;
            let exact = f64::from(x).tanh();
            let got = f64::from(tanh_f32(x));
            abs = abs.max((got - exact).abs());
            if x != 0.0 {
                rel = rel.max(((got - exact) / exact).abs());
            }
        }
        assert!(abs < 3e-7, "worst abs error {abs}");
        assert!(rel < 1e-6, "worst rel error {rel}");
        for tiny in [1e-30f32, -1e-20, 1e-8] {
            assert!((tanh_f32(tiny) / tiny - 1.0).abs() < 1e-6);
        }
        assert_eq!(tanh_f32(0.0), 0.0);
        assert_eq!(tanh_f32(100.0), 1.0);
        assert_eq!(tanh_f32(f32::NEG_INFINITY), -1.0);
        assert_eq!(tanh_f32(f32::NAN).abs(), 1.0);
    }

    proptest! {
        #[test]
        fn relative_error_is_small_away_from_zero(x in -30.0..30.0f64) {
            prop_assume!(x.abs() > 1e-3);
            prop_assert!(((tanh(x) - x.tanh()) / x.tanh()).abs() < 1e-13);
        }
    }
}
