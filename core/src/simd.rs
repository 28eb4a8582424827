//! Helpers for the loops the compiler vectorises: a copy compiled for AVX2 chosen at run time,
//! and a sum split over four lanes.
//!
//! The workspace builds for the x86-64 baseline (SSE2, two `f64` lanes) so that one binary runs
//! on every node of a cluster. [`avx2_dispatch!`] compiles a hot loop a second time with AVX2
//! (four lanes) and picks it when the CPU has it. Neither copy uses fused multiply-add and Rust
//! never reorders floating-point operations, so both copies round identically: results are
//! bit-identical on every machine.

use crate::real::Real;

/// Defines `fn $name(args) -> ret` that calls `$body(args)`, an `#[inline(always)]` function,
/// through a copy compiled for AVX2 when the CPU has it, and directly otherwise.
macro_rules! avx2_dispatch {
    ($(#[$meta:meta])* $vis:vis fn $name:ident $(<$($g:ident: $bound:path),*>)? ($($arg:ident: $ty:ty),* $(,)?) $(-> $ret:ty)? => $body:ident) => {
        $(#[$meta])*
        $vis fn $name $(<$($g: $bound),*>)? ($($arg: $ty),*) $(-> $ret)? {
            #[cfg(target_arch = "x86_64")]
            {
                #[target_feature(enable = "avx2")]
                fn avx2 $(<$($g: $bound),*>)? ($($arg: $ty),*) $(-> $ret)? {
                    $body($($arg),*)
                }
                if std::is_x86_feature_detected!("avx2") {
                    // SAFETY: the CPU supports AVX2, the only feature `avx2` is compiled for.
                    #[allow(unsafe_code)]
                    return unsafe { avx2($($arg),*) };
                }
            }
            $body($($arg),*)
        }
    };
}
pub(crate) use avx2_dispatch;

/// Sum of `x`, in `f64`, in four interleaved partial sums (lane `j mod 4`), added at the end as
/// `(s0 + s1) + (s2 + s3)`: a fixed order, so the same bits every time, and four independent
/// chains that vectorise where a single running sum would be one long dependency.
#[inline(always)]
pub fn sum4<R: Real>(x: &[R]) -> f64 {
    let mut acc = [0.0; 4];
    let chunks = x.chunks_exact(4);
    let rest = chunks.remainder();
    for c in chunks {
        for k in 0..4 {
            acc[k] += c[k].get();
        }
    }
    for (a, r) in acc.iter_mut().zip(rest) {
        *a += r.get();
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sum4_adds_every_value() {
        for n in 0..11 {
            let x: Vec<f64> = (0..n).map(|i| i as f64 + 0.5).collect();
            assert_eq!(sum4(&x), x.iter().sum::<f64>(), "n = {n}");
        }
    }
}
