//! Helpers for the loops the compiler vectorises: copies compiled for wider vector units chosen
//! at run time, and a sum split over sixteen lanes.
//!
//! The workspace builds for the x86-64 baseline (SSE2, two `f64` lanes) so that one binary runs
//! on every node of a cluster. `dispatch!` compiles a hot loop twice more, for AVX2 (four
//! lanes) and for AVX-512 (eight), each with fused multiply-add, and picks the widest the CPU
//! has. Rust never reorders or contracts floating-point operations, and a fused multiply-add is
//! written out where one is wanted ([`Real::fma`]): an instruction in the vector copies, libm's
//! correctly rounded `fma` in the baseline. So every copy rounds identically: results are
//! bit-identical on every machine.

use crate::real::Real;

/// The instruction sets the dispatched loops have copies for, narrowest first.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Isa {
    /// x86-64 baseline (SSE2), or any other architecture.
    Baseline,
    /// AVX2 and FMA.
    Avx2,
    /// AVX-512 F, DQ and VL (with AVX2 and FMA).
    Avx512,
}

impl Isa {
    /// The widest set this CPU has, found once per process (every dispatched call asks).
    pub fn detected() -> Self {
        static DETECTED: std::sync::OnceLock<Isa> = std::sync::OnceLock::new();
        *DETECTED.get_or_init(Self::probe)
    }

    fn probe() -> Self {
        #[cfg(target_arch = "x86_64")]
        {
            use std::arch::is_x86_feature_detected as has;
            let avx2 = has!("avx2") && has!("fma");
            if avx2 && has!("avx512f") && has!("avx512dq") && has!("avx512vl") {
                return Isa::Avx512;
            }
            if avx2 {
                return Isa::Avx2;
            }
        }
        Isa::Baseline
    }

    /// The set's name, as a result's provenance gives it: `baseline`, `avx2`, `avx512`.
    pub fn name(self) -> &'static str {
        match self {
            Isa::Baseline => "baseline",
            Isa::Avx2 => "avx2",
            Isa::Avx512 => "avx512",
        }
    }

    /// Every set this CPU can run, narrowest first.
    pub fn available() -> Vec<Self> {
        [Isa::Baseline, Isa::Avx2, Isa::Avx512].into_iter().filter(|&isa| isa <= Isa::detected()).collect()
    }
}

#[cfg(test)]
thread_local! {
    static FORCED: std::cell::Cell<Option<Isa>> = const { std::cell::Cell::new(None) };
}

/// The set the dispatched loops use on this thread: [`Isa::detected`], or in tests the one
/// [`with_isa`] forces.
#[inline]
pub(crate) fn isa() -> Isa {
    #[cfg(test)]
    if let Some(isa) = FORCED.with(std::cell::Cell::get) {
        return isa;
    }
    Isa::detected()
}

/// Runs `f` with the dispatched loops of this thread held to `isa` (which the CPU must have), to
/// compare the copies.
#[cfg(test)]
pub(crate) fn with_isa<T>(isa: Isa, f: impl FnOnce() -> T) -> T {
    assert!(isa <= Isa::detected(), "this CPU has no {isa:?}");
    let before = FORCED.with(|c| c.replace(Some(isa)));
    let out = f();
    FORCED.with(|c| c.set(before));
    out
}

/// Calls `f` under every [`Isa`] this CPU has and asserts that each gives the baseline's result
/// (`same` compares two results bit for bit).
#[cfg(test)]
pub(crate) fn assert_same_under_every_isa<T: std::fmt::Debug>(f: impl Fn() -> T, same: impl Fn(&T, &T) -> bool) {
    let base = with_isa(Isa::Baseline, &f);
    for isa in Isa::available() {
        let out = with_isa(isa, &f);
        assert!(same(&base, &out), "the {isa:?} copy differs from the baseline's");
    }
}

/// Defines `fn $name(args) -> ret` that calls `$body(args)`, an `#[inline(always)]` function,
/// through its copy for the widest [`Isa`] the CPU has.
macro_rules! dispatch {
    ($(#[$meta:meta])* $vis:vis fn $name:ident $(<$($g:ident: $bound:path),*>)? ($($arg:ident: $ty:ty),* $(,)?) $(-> $ret:ty)? => $body:ident) => {
        $(#[$meta])*
        $vis fn $name $(<$($g: $bound),*>)? ($($arg: $ty),*) $(-> $ret)? {
            #[cfg(target_arch = "x86_64")]
            {
                #[target_feature(enable = "avx2,fma,avx512f,avx512dq,avx512vl")]
                fn avx512 $(<$($g: $bound),*>)? ($($arg: $ty),*) $(-> $ret)? {
                    $body($($arg),*)
                }
                #[target_feature(enable = "avx2,fma")]
                fn avx2 $(<$($g: $bound),*>)? ($($arg: $ty),*) $(-> $ret)? {
                    $body($($arg),*)
                }
                match $crate::simd::isa() {
                    // SAFETY: `isa()` is never wider than `Isa::detected()`, the features the CPU has.
                    #[allow(unsafe_code)]
                    $crate::simd::Isa::Avx512 => return unsafe { avx512($($arg),*) },
                    #[allow(unsafe_code)]
                    $crate::simd::Isa::Avx2 => return unsafe { avx2($($arg),*) },
                    $crate::simd::Isa::Baseline => {}
                }
            }
            $body($($arg),*)
        }
    };
}
pub(crate) use dispatch;

/// Partial sums of [`sum16`]: enough independent chains to hide the addition's latency at any
/// vector width (two AVX-512 registers, four AVX2, eight SSE2).
const SUM_LANES: usize = 16;

/// Sum of `x`, in `f64`, in sixteen interleaved partial sums (lane `j mod 16`), added at the end
/// pairwise in a fixed tree: a fixed order, so the same bits every time, and independent chains
/// that vectorise where a single running sum would be one long dependency. (With four partial
/// sums the compiler kept one vector register, and each row's sums waited on its latency.)
#[inline(always)]
pub fn sum16<R: Real>(x: &[R]) -> f64 {
    let mut acc = [0.0; SUM_LANES];
    let chunks = x.chunks_exact(SUM_LANES);
    let rest = chunks.remainder();
    for c in chunks {
        for k in 0..SUM_LANES {
            acc[k] += c[k].get();
        }
    }
    for (a, r) in acc.iter_mut().zip(rest) {
        *a += r.get();
    }
    let mut width = SUM_LANES;
    while width > 1 {
        width /= 2;
        for k in 0..width {
            acc[k] += acc[k + width];
        }
    }
    acc[0]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sum16_adds_every_value() {
        for n in 0..40 {
            let x: Vec<f64> = (0..n).map(|i| i as f64 + 0.5).collect();
            assert_eq!(sum16(&x), x.iter().sum::<f64>(), "n = {n}");
        }
    }
}
