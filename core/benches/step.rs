//! Step cost of the solver, in figures a reader can compare across machines and sizes.
//!
//! - `lattice_step/L`: one Euler step at alpha 0.3, B 4, gd 0.1, dt 0.01, after a warm-up that
//!   takes the sample past its first plastic events. Throughput is in sites, so criterion's
//!   `elem/s` inverts to ns per site per step. `lattice_step_2_threads/L`: the same with
//!   [`Parallelism::Threads`]`(2)`. `lattice_step_alpha0/256`: at alpha = 0, where the force loop
//!   drops the coupling.
//! - `fft_floor/L`: one real 2D FFT each way as realfft/rustfft do them (a real FFT per row, a
//!   complex FFT per column), on buffers already in place, without transposes: what a spectral
//!   solve of the step's multiplier field would need. (The step does the row transforms and
//!   replaces the column ones by recursive filters; a step that projects the three force fields
//!   mode by mode needs three times these transforms.)
//! - `force_loop/L` (and `force_loop_f32/256`): the local force loop alone, a row at a time, for
//!   the step's breakdown.
//!
//! `scripts/bench-report` turns the medians into `docs/PERFORMANCE.md`.

#[path = "common/mod.rs"]
mod common;

use std::time::Duration;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use realfft::RealFftPlanner;
use rustfft::num_complex::Complex64;
use rustfft::FftPlanner;
use yieldsweep_core::forces::{self, SiteState};
use yieldsweep_core::lattice::Parallelism;
use yieldsweep_core::real::Real;

use common::{warm_lattice, warm_lattice_at, SIZES};

fn config<'a>(c: &'a mut Criterion, name: &str) -> criterion::BenchmarkGroup<'a, criterion::measurement::WallTime> {
    let mut g = c.benchmark_group(name);
    g.sample_size(10).warm_up_time(Duration::from_millis(500)).measurement_time(Duration::from_secs(2));
    g
}

fn lattice_step(c: &mut Criterion) {
    step_group::<f64>(c, "lattice_step", 0.3, Parallelism::Serial, &SIZES);
    step_group::<f32>(c, "lattice_step_f32", 0.3, Parallelism::Serial, &SIZES);
    let two = Parallelism::Threads(std::num::NonZeroUsize::new(2).unwrap());
    step_group::<f64>(c, "lattice_step_2_threads", 0.3, two, &SIZES[1..]);
    step_group::<f64>(c, "lattice_step_alpha0", 0.0, Parallelism::Serial, &[256]);
}

fn step_group<R: Real>(c: &mut Criterion, name: &str, alpha: f64, parallelism: Parallelism, sizes: &[usize]) {
    let mut g = config(c, name);
    for &l in sizes {
        g.throughput(Throughput::Elements((l * l) as u64));
        // Built on first use: criterion skips the closures of benches a filter leaves out, and a
        // warm-up at L = 1024 costs seconds.
        let mut lat = None;
        g.bench_function(BenchmarkId::from_parameter(l), |b| {
            // On the lattice's own threads, as a point runs its steps.
            let warm = lat.take().unwrap_or_else(|| warm_lattice_at::<R>(alpha, l, parallelism));
            lat = Some(warm.with_own_threads(|mut lat| {
                b.iter(|| lat.step().unwrap());
                lat
            }));
        });
    }
    g.finish();
}

/// The local force loop alone ([`forces::local_forces`]) on a warmed state, a row at a time as
/// the step calls it, per site: in f64 at every size (the step's breakdown against the floors),
/// in f32 at L = 256.
fn force_loop(c: &mut Criterion) {
    force_loop_in::<f64>(c, "force_loop", &SIZES);
    force_loop_in::<f32>(c, "force_loop_f32", &[256]);
}

fn force_loop_in<R: Real>(c: &mut Criterion, name: &str, sizes: &[usize]) {
    let mut g = config(c, name);
    for &l in sizes {
        g.throughput(Throughput::Elements((l * l) as u64));
        let mut setup = None;
        g.bench_function(BenchmarkId::from_parameter(l), |b| {
            let (lat, out) = setup.get_or_insert_with(|| {
                (warm_lattice::<f64>(l, Parallelism::Serial), [0, 1, 2].map(|_| vec![R::default(); l * l]))
            });
            let coupling = lat.params().material.coupling;
            let (b2, b3) = (&lat.basins2, &lat.basins3);
            b.iter(|| {
                let [o1, o2, o3] = out.each_mut().map(|o| o.chunks_exact_mut(l));
                for (i, ((o1, o2), o3)) in o1.zip(o2).zip(o3).enumerate() {
                    let row = i * l..(i + 1) * l;
                    let state = SiteState {
                        e: lat.e.each_ref().map(|e| &e[row.clone()]),
                        e0: [&b2.e0[row.clone()], &b3.e0[row.clone()]],
                        inv_d: [&b2.inv_d()[row.clone()], &b3.inv_d()[row.clone()]],
                    };
                    forces::local_forces(&coupling, state, [o1, o2, o3]);
                }
            })
        });
    }
    g.finish();
}

/// Buffers and plans for the bare transforms of one step.
struct FftFloor {
    l: usize,
    h: usize,
    real: Vec<f64>,
    rows: Vec<Complex64>,
    r2c: std::sync::Arc<dyn realfft::RealToComplex<f64>>,
    c2r: std::sync::Arc<dyn realfft::ComplexToReal<f64>>,
    fwd: std::sync::Arc<dyn rustfft::Fft<f64>>,
    inv: std::sync::Arc<dyn rustfft::Fft<f64>>,
    scratch: Vec<Complex64>,
}

impl FftFloor {
    fn new(l: usize) -> Self {
        let h = l / 2 + 1;
        let mut rp = RealFftPlanner::<f64>::new();
        let mut cp = FftPlanner::<f64>::new();
        let (r2c, c2r) = (rp.plan_fft_forward(l), rp.plan_fft_inverse(l));
        let (fwd, inv) = (cp.plan_fft_forward(l), cp.plan_fft_inverse(l));
        let scratch_len = [
            r2c.get_scratch_len(),
            c2r.get_scratch_len(),
            fwd.get_inplace_scratch_len(),
            inv.get_inplace_scratch_len(),
        ];
        let real = (0..l * l).map(|s| ((s * 7919) % 1013) as f64 / 1013.0 - 0.5).collect();
        Self {
            l,
            h,
            real,
            rows: vec![Complex64::default(); l * h],
            r2c,
            c2r,
            fwd,
            inv,
            scratch: vec![Complex64::default(); scratch_len.into_iter().max().unwrap()],
        }
    }

    /// One real 2D transform each way: rows, then columns, and back. The column transforms run
    /// on the row buffer as it lies (`H` runs of `L` values, the same work as after a
    /// transpose); the output is scaled so repeated calls stay finite, as a real inverse must be.
    fn round_trip(&mut self) {
        let (l, h) = (self.l, self.h);
        for (r, o) in self.real.chunks_exact_mut(l).zip(self.rows.chunks_exact_mut(h)) {
            self.r2c.process_with_scratch(r, o, &mut self.scratch).unwrap();
        }
        self.fwd.process_with_scratch(&mut self.rows, &mut self.scratch);
        self.inv.process_with_scratch(&mut self.rows, &mut self.scratch);
        let scale = 1.0 / (l * l) as f64;
        for (r, o) in self.rows.chunks_exact_mut(h).zip(self.real.chunks_exact_mut(l)) {
            r[0].im = 0.0;
            r[h - 1].im = 0.0;
            self.c2r.process_with_scratch(r, o, &mut self.scratch).unwrap();
            o.iter_mut().for_each(|x| *x *= scale);
        }
    }
}

fn fft_floor(c: &mut Criterion) {
    let mut g = config(c, "fft_floor");
    for l in SIZES {
        let mut f = FftFloor::new(l);
        g.throughput(Throughput::Elements((l * l) as u64));
        g.bench_function(BenchmarkId::from_parameter(l), |b| b.iter(|| f.round_trip()));
    }
    g.finish();
}

criterion_group!(benches, lattice_step, force_loop, fft_floor);
criterion_main!(benches);
