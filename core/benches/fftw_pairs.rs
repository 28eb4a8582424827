//! The step against FFTW, measured in pairs: the headline ratio of `docs/PERFORMANCE.md`.
//!
//! For each L, samples alternate between a lattice step (the state of the `step` bench, on its
//! own thread) and an FFTW round trip: one real 2D forward (`r2c_2d`) and one inverse
//! (`c2r_2d`) transform of `L x L` values with the rescale an inverse needs, planned with
//! `FFTW_MEASURE`, single-threaded, as a C or Fortran code would call it. A sample lasts at
//! least [`SAMPLE`]; each pair gives a ratio, and the figures are medians over the pairs. On a
//! shared machine whose speed drifts from minute to minute, a ratio of two numbers measured a
//! second apart is the only one worth quoting.
//!
//! A step that projects the three force fields mode by mode, as MODEL.md writes the projection,
//! needs three such round trips: the *conventional* floor. Both precisions are measured: the
//! f64 and f32 steps against the f64 and f32 round trips.
//!
//! Needs Debian's `libfftw3-dev` (`apt-get install -y libfftw3-dev`), hence the feature:
//! `cargo bench -p yieldsweep-core --features fftw-bench --bench fftw_pairs [-- L ...]`.
//! Prints one JSON object per L and precision.

// FFTW is a C library: its plans and buffers are raw pointers behind the safe `RoundTrip` below.
#![allow(unsafe_code)]

#[path = "common/mod.rs"]
mod common;

use std::os::raw::{c_int, c_uint, c_void};
use std::time::{Duration, Instant};

use yieldsweep_core::lattice::{Lattice, Parallelism};
use yieldsweep_core::real::Real;

/// Pairs per size.
const PAIRS: usize = 15;
/// Shortest sample: long enough that the timer and one-off stalls do not matter.
const SAMPLE: Duration = Duration::from_millis(40);
/// `FFTW_MEASURE`: plan by timing candidates.
const FFTW_MEASURE: c_uint = 0;

macro_rules! fftw {
    ($module:ident, $lib:literal, $real:ty, $malloc:ident, $free:ident, $r2c:ident, $c2r:ident, $execute:ident, $destroy:ident) => {
        mod $module {
            use super::*;

            #[link(name = $lib)]
            extern "C" {
                fn $malloc(n: usize) -> *mut c_void;
                fn $free(p: *mut c_void);
                fn $r2c(n0: c_int, n1: c_int, input: *mut $real, output: *mut [$real; 2], flags: c_uint)
                    -> *mut c_void;
                fn $c2r(n0: c_int, n1: c_int, input: *mut [$real; 2], output: *mut $real, flags: c_uint)
                    -> *mut c_void;
                fn $execute(plan: *const c_void);
                fn $destroy(plan: *mut c_void);
            }

            /// Plans and FFTW-allocated buffers for round trips of `L x L` values.
            pub struct RoundTrip {
                n: usize,
                real: *mut $real,
                spectrum: *mut [$real; 2],
                forward: *mut c_void,
                inverse: *mut c_void,
            }

            impl RoundTrip {
                pub fn new(l: usize) -> Self {
                    let (n, h) = (l * l, l * (l / 2 + 1));
                    let side = c_int::try_from(l).expect("L fits a C int");
                    // SAFETY: the buffers are allocated with the sizes the plans are made for and
                    // checked non-null; planning with FFTW_MEASURE overwrites them, so they are
                    // filled afterwards.
                    unsafe {
                        let real = $malloc(n * std::mem::size_of::<$real>()) as *mut $real;
                        let spectrum = $malloc(h * std::mem::size_of::<[$real; 2]>()) as *mut [$real; 2];
                        assert!(!real.is_null() && !spectrum.is_null(), "fftw_malloc failed");
                        let forward = $r2c(side, side, real, spectrum, FFTW_MEASURE);
                        let inverse = $c2r(side, side, spectrum, real, FFTW_MEASURE);
                        assert!(!forward.is_null() && !inverse.is_null(), "FFTW planning failed");
                        for s in 0..n {
                            *real.add(s) = (((s * 7919) % 1013) as f64 / 1013.0 - 0.5) as $real;
                        }
                        Self { n, real, spectrum, forward, inverse }
                    }
                }

                /// One forward and one inverse transform, and the inverse's rescale (so that
                /// repeated round trips stay finite).
                pub fn run(&mut self) {
                    let scale = 1.0 / self.n as $real;
                    // SAFETY: the plans and buffers were made together in `new` and live until drop.
                    unsafe {
                        $execute(self.forward);
                        $execute(self.inverse);
                        std::slice::from_raw_parts_mut(self.real, self.n).iter_mut().for_each(|x| *x *= scale);
                    }
                }
            }

            // SAFETY: FFTW's execute may run on any thread as long as one plan is not executed
            // concurrently; a `RoundTrip` is used by one thread at a time (`&mut self`).
            unsafe impl Send for RoundTrip {}

            impl Drop for RoundTrip {
                fn drop(&mut self) {
                    // SAFETY: made in `new`, destroyed once.
                    unsafe {
                        $destroy(self.forward);
                        $destroy(self.inverse);
                        $free(self.real as *mut c_void);
                        $free(self.spectrum as *mut c_void);
                    }
                }
            }
        }
    };
}

fftw!(
    double,
    "fftw3",
    f64,
    fftw_malloc,
    fftw_free,
    fftw_plan_dft_r2c_2d,
    fftw_plan_dft_c2r_2d,
    fftw_execute,
    fftw_destroy_plan
);
fftw!(
    single,
    "fftw3f",
    f32,
    fftwf_malloc,
    fftwf_free,
    fftwf_plan_dft_r2c_2d,
    fftwf_plan_dft_c2r_2d,
    fftwf_execute,
    fftwf_destroy_plan
);

/// Repetitions of `f` that last at least [`SAMPLE`].
fn calibrate(mut f: impl FnMut()) -> usize {
    let mut reps = 1;
    loop {
        let t = Instant::now();
        (0..reps).for_each(|_| f());
        if t.elapsed() >= SAMPLE {
            return reps;
        }
        reps *= 2;
    }
}

/// ns per site of `reps` calls of `f`.
fn sample(sites: usize, reps: usize, mut f: impl FnMut()) -> f64 {
    let t = Instant::now();
    (0..reps).for_each(|_| f());
    t.elapsed().as_secs_f64() * 1e9 / (reps * sites) as f64
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// Pairs of (step, FFTW round trip) samples at one size and precision, as one JSON line.
fn pairs<R: Real>(l: usize, lattice: Lattice<R>, mut round_trip: impl FnMut() + Send) -> String {
    let sites = l * l;
    lattice.with_own_threads(|mut lat| {
        let mut step = || {
            lat.step().unwrap();
        };
        let (step_reps, fft_reps) = (calibrate(&mut step), calibrate(&mut round_trip));
        let (mut steps, mut ffts, mut ratios) = (vec![], vec![], vec![]);
        for _ in 0..PAIRS {
            let s = sample(sites, step_reps, &mut step);
            let f = sample(sites, fft_reps, &mut round_trip);
            steps.push(s);
            ffts.push(f);
            ratios.push(s / f);
        }
        let (step, fft, ratio) = (median(steps), median(ffts), median(ratios));
        format!(
            "{{\"l\": {l}, \"precision\": \"{}\", \"step_ns_per_site\": {step:.3}, \"fftw_round_trip_ns_per_site\": {fft:.3}, \
             \"step_per_round_trip\": {ratio:.4}, \"step_per_conventional\": {:.4}, \"pairs\": {PAIRS}}}",
            R::NAME,
            ratio / 3.0
        )
    })
}

fn main() {
    // `cargo bench` passes `--bench`; any other argument is a size.
    let sizes: Vec<usize> = std::env::args().skip(1).filter_map(|a| a.parse().ok()).collect();
    let sizes = if sizes.is_empty() { common::SIZES.to_vec() } else { sizes };
    for l in sizes {
        let mut f64_trip = double::RoundTrip::new(l);
        println!("{}", pairs(l, common::warm_lattice::<f64>(l, Parallelism::Serial), || f64_trip.run()));
        let mut f32_trip = single::RoundTrip::new(l);
        println!("{}", pairs(l, common::warm_lattice::<f32>(l, Parallelism::Serial), || f32_trip.run()));
    }
}
