//! The instruction set of the hand-written kernels, chosen at run time. The workspace builds
//! for the x86-64 baseline (SSE2), so its binaries run on any x86-64 CPU; each hot kernel
//! (the NCDS layers, the MLP distance field, the fused training loss) is compiled again with
//! `#[target_feature(enable = "avx2,fma")]` (x86-64-v3's floating-point part) and, for the
//! NCDS and MLP inference kernels, with AVX-512 (x86-64-v4's vector part), and
//! [`with_isa!`](crate::with_isa) calls the highest copy the CPU runs.
//!
//! All copies compute the same numbers bit for bit: the kernels never let the compiler
//! contract `a · b + c` into a fused multiply-add (Rust does not without `mul_add`, which is
//! exact on every level) and vectorisation keeps every sum in its written order.
//!
//! A kernel is an `#[inline(always)]` body, a safe `#[target_feature]` wrapper around it and a
//! call through [`with_isa!`](crate::with_isa). Plain target-feature functions are used rather
//! than a closure-based dispatcher (`pulp`): passing the kernel as a closure kept LLVM from
//! vectorising the NCDS `tanh` (measured: 18 µs per velocity against 8.8 µs).
//!
//! ```
//! use fields::simd::Isa;
//!
//! #[inline(always)]
//! fn body(v: &[f64]) -> f64 {
//!     v.iter().sum()
//! }
//! #[cfg(target_arch = "x86_64")]
//! #[target_feature(enable = "avx2,fma")]
//! fn body_v3(v: &[f64]) -> f64 {
//!     body(v)
//! }
//! fn sum(isa: Isa, v: &[f64]) -> f64 {
//!     fields::with_isa!(isa, body_v3(v), body(v))
//! }
//! let v = [1.0, 2.0, 3.5];
//! // Every level gives the same bits.
//! assert_eq!(sum(Isa::Portable, &v), sum(Isa::best(), &v));
//! assert_eq!(sum(Isa::X86V3, &v), 6.5); // runs portably where the CPU lacks AVX2
//! ```

/// An instruction-set level a kernel is compiled for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Isa {
    /// The x86-64 baseline (SSE2), or any other architecture: two doubles per vector.
    Portable,
    /// x86-64-v3 (AVX2, FMA, BMI; every x86 CPU since 2013–2015): four doubles per vector,
    /// fused multiply-adds.
    X86V3,
    /// x86-64-v4's vector part (AVX-512 F, VL, DQ, BW on top of x86-64-v3; Intel server CPUs
    /// since 2017, AMD since Zen 4): eight doubles per vector, 32 vector registers.
    X86V4,
}

impl Isa {
    /// Every level, lowest first.
    pub const ALL: [Isa; 3] = [Isa::Portable, Isa::X86V3, Isa::X86V4];

    /// Its name: `portable`, `x86-64-v3`, `x86-64-v4`.
    pub fn name(self) -> &'static str {
        match self {
            Isa::Portable => "portable",
            Isa::X86V3 => "x86-64-v3",
            Isa::X86V4 => "x86-64-v4",
        }
    }

    /// Whether this CPU runs code of this level (detected by `cpuid` once, then cached).
    pub fn supported(self) -> bool {
        match self {
            Isa::Portable => true,
            Isa::X86V3 => avx2_fma(),
            Isa::X86V4 => avx2_fma() && avx512(),
        }
    }

    /// The highest level this CPU supports.
    pub fn best() -> Isa {
        Isa::ALL
            .into_iter()
            .rev()
            .find(|isa| isa.supported())
            .unwrap_or(Isa::Portable)
    }

    /// The level a kernel asked for `self` runs at: the highest level up to `self` that this
    /// CPU supports, among those the kernel has copies for (`highest`: [`Isa::X86V4`] for
    /// kernels with every copy, [`Isa::X86V3`] for those without an AVX-512 one).
    #[inline]
    pub fn runs_at(self, highest: Isa) -> Isa {
        Isa::ALL
            .into_iter()
            .rev()
            .find(|&isa| isa <= self && isa <= highest && isa.supported())
            .unwrap_or(Isa::Portable)
    }

    /// The level the kernels' plain entry points use: [`Isa::best`] (their `*_at`
    /// variants take a level, for tests and comparisons).
    #[inline]
    pub fn current() -> Isa {
        Isa::best()
    }
}

#[cfg(target_arch = "x86_64")]
#[inline]
fn avx2_fma() -> bool {
    std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
}

#[cfg(not(target_arch = "x86_64"))]
#[inline]
fn avx2_fma() -> bool {
    false
}

#[cfg(target_arch = "x86_64")]
#[inline]
fn avx512() -> bool {
    std::arch::is_x86_feature_detected!("avx512f")
        && std::arch::is_x86_feature_detected!("avx512vl")
        && std::arch::is_x86_feature_detected!("avx512dq")
        && std::arch::is_x86_feature_detected!("avx512bw")
}

#[cfg(not(target_arch = "x86_64"))]
#[inline]
fn avx512() -> bool {
    false
}

/// Calls the copy of a kernel compiled for the level [`Isa::runs_at`] picks, the one place
/// the workspace's `unsafe` lives: calling a target-feature function is unsafe exactly because
/// the CPU might lack the features, which the macro checks first.
///
/// - `with_isa!(isa, v4_call, v3_call, portable_call)` for a kernel with every copy;
/// - `with_isa!(isa, v3_call, portable_call)` for one without an AVX-512 copy (asked for
///   [`Isa::X86V4`], it runs its x86-64-v3 copy).
///
/// `v4_call` and `v3_call` are each one call of a safe function compiled with
/// `#[target_feature(enable = "avx512f,avx512vl,avx512dq,avx512bw,avx2,fma")]` and `#[target_feature(enable = "avx2,fma")]`, with plain arguments:
/// the macro wraps them in `unsafe`, so they must not hold anything else that needs `unsafe`.
/// On other architectures `portable_call` runs.
#[macro_export]
macro_rules! with_isa {
    ($isa:expr, $v3:expr, $portable:expr $(,)?) => {{
        #[cfg(target_arch = "x86_64")]
        let out = match $crate::simd::Isa::runs_at($isa, $crate::simd::Isa::X86V3) {
            // SAFETY: `runs_at` returns X86V3 only where the CPU has AVX2 and FMA, all the
            // target-feature function needs. The contract of the macro is that `$v3` is one
            // call of such a function with plain arguments, nothing else that needs `unsafe`.
            #[allow(unsafe_code, clippy::macro_metavars_in_unsafe)]
            $crate::simd::Isa::X86V3 => unsafe { $v3 },
            _ => $portable,
        };
        #[cfg(not(target_arch = "x86_64"))]
        let out = {
            let _ = $isa;
            $portable
        };
        out
    }};
    ($isa:expr, $v4:expr, $v3:expr, $portable:expr $(,)?) => {{
        #[cfg(target_arch = "x86_64")]
        let out = match $crate::simd::Isa::runs_at($isa, $crate::simd::Isa::X86V4) {
            // SAFETY: `runs_at` returns X86V4 only where the CPU has AVX-512 F, VL, DQ, BW,
            // AVX2 and FMA, all `$v4` needs; X86V3 only where it has AVX2 and FMA, all `$v3`
            // needs. Each is one call of such a function with plain arguments.
            #[allow(unsafe_code, clippy::macro_metavars_in_unsafe)]
            $crate::simd::Isa::X86V4 => unsafe { $v4 },
            #[allow(unsafe_code, clippy::macro_metavars_in_unsafe)]
            $crate::simd::Isa::X86V3 => unsafe { $v3 },
            _ => $portable,
        };
        #[cfg(not(target_arch = "x86_64"))]
        let out = {
            let _ = $isa;
            $portable
        };
        out
    }};
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn levels_are_ordered_and_the_current_one_is_supported() {
        assert!(Isa::Portable < Isa::X86V3 && Isa::X86V3 < Isa::X86V4);
        assert!(Isa::Portable.supported());
        assert!(Isa::current().supported());
        assert_eq!(
            Isa::ALL.map(Isa::name),
            ["portable", "x86-64-v3", "x86-64-v4"]
        );
        // AVX-512 implies the level below.
        assert!(!Isa::X86V4.supported() || Isa::X86V3.supported());
    }

    #[test]
    fn runs_at_picks_the_highest_supported_level_up_to_the_request() {
        for isa in Isa::ALL {
            for highest in Isa::ALL {
                let got = isa.runs_at(highest);
                assert!(got <= isa && got <= highest && got.supported());
                // Nothing higher would have done.
                for better in Isa::ALL.into_iter().filter(|&b| b > got) {
                    assert!(better > isa || better > highest || !better.supported());
                }
            }
        }
        assert_eq!(Isa::Portable.runs_at(Isa::X86V4), Isa::Portable);
        assert_eq!(Isa::X86V4.runs_at(Isa::Portable), Isa::Portable);
    }

    /// Tells the test which copy ran.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    fn v3_copy() -> Isa {
        Isa::X86V3
    }

    /// Tells the test which copy ran.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f,avx512vl,avx512dq,avx512bw,avx2,fma")]
    fn v4_copy() -> Isa {
        Isa::X86V4
    }

    #[cfg(not(target_arch = "x86_64"))]
    fn v3_copy() -> Isa {
        Isa::X86V3
    }

    #[cfg(not(target_arch = "x86_64"))]
    fn v4_copy() -> Isa {
        Isa::X86V4
    }

    #[test]
    fn with_isa_runs_the_copy_asked_for_only_where_supported() {
        let ran = |isa: Isa| crate::with_isa!(isa, v4_copy(), v3_copy(), Isa::Portable);
        let ran_no_v4 = |isa: Isa| crate::with_isa!(isa, v3_copy(), Isa::Portable);
        for isa in Isa::ALL {
            if cfg!(target_arch = "x86_64") {
                assert_eq!(ran(isa), isa.runs_at(Isa::X86V4));
                assert_eq!(ran_no_v4(isa), isa.runs_at(Isa::X86V3));
            } else {
                assert_eq!(ran(isa), Isa::Portable);
            }
        }
        assert_eq!(ran(Isa::current()), Isa::current());
    }
}
