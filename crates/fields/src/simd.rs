//! The instruction set of the hand-written kernels, chosen at run time. The workspace builds
//! for the x86-64 baseline (SSE2), so its binaries run on any x86-64 CPU; each hot kernel
//! (the NCDS layers, the MLP distance field, the fused training loss) is compiled a second
//! time with `#[target_feature(enable = "avx2,fma")]` (x86-64-v3's floating-point part), and
//! [`with_isa!`](crate::with_isa) calls that copy only where the CPU has it.
//!
//! Both copies compute the same numbers bit for bit: the kernels never let the compiler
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
}

impl Isa {
    /// Every level, lowest first.
    pub const ALL: [Isa; 2] = [Isa::Portable, Isa::X86V3];

    /// Its name: `portable`, `x86-64-v3`.
    pub fn name(self) -> &'static str {
        match self {
            Isa::Portable => "portable",
            Isa::X86V3 => "x86-64-v3",
        }
    }

    /// Whether this CPU runs code of this level (detected by `cpuid` once, then cached).
    pub fn supported(self) -> bool {
        match self {
            Isa::Portable => true,
            Isa::X86V3 => avx2_fma(),
        }
    }

    /// The highest level this CPU supports.
    pub fn best() -> Isa {
        if Isa::X86V3.supported() {
            Isa::X86V3
        } else {
            Isa::Portable
        }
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

/// `with_isa!(isa, v3_call, portable_call)`: evaluates `v3_call` (one call of a safe function
/// compiled with `#[target_feature(enable = "avx2,fma")]`, with plain arguments: the macro
/// wraps it in `unsafe`, so it must not hold anything else that needs `unsafe`) where `isa` is
/// [`Isa::X86V3`] and this CPU supports it, and `portable_call` otherwise (and on every other
/// architecture). The one place the workspace's `unsafe` lives: calling a target-feature
/// function is unsafe exactly because the CPU might lack the features, which the macro checks
/// first.
#[macro_export]
macro_rules! with_isa {
    ($isa:expr, $v3:expr, $portable:expr $(,)?) => {{
        #[cfg(target_arch = "x86_64")]
        let out = if $isa == $crate::simd::Isa::X86V3 && $crate::simd::Isa::X86V3.supported() {
            // SAFETY: the CPU has AVX2 and FMA (checked on this line), all the target-feature
            // function needs. The contract of the macro is that `$v3` is one call of such a
            // function with plain arguments, nothing else that needs `unsafe`.
            #[allow(unsafe_code, clippy::macro_metavars_in_unsafe)]
            unsafe {
                $v3
            }
        } else {
            $portable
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
        assert!(Isa::Portable < Isa::X86V3);
        assert!(Isa::Portable.supported());
        assert!(Isa::current().supported());
        assert_eq!(Isa::ALL.map(Isa::name), ["portable", "x86-64-v3"]);
    }

    /// Returns true: tells the test that the target-feature copy ran.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    fn v3_copy() -> bool {
        true
    }

    #[cfg(not(target_arch = "x86_64"))]
    fn v3_copy() -> bool {
        true
    }

    #[test]
    fn with_isa_runs_the_copy_asked_for_only_where_supported() {
        let ran_v3 = |isa: Isa| crate::with_isa!(isa, v3_copy(), false);
        assert!(!ran_v3(Isa::Portable));
        assert_eq!(ran_v3(Isa::X86V3), Isa::X86V3.supported());
        assert_eq!(ran_v3(Isa::current()), Isa::current() == Isa::X86V3);
    }
}
