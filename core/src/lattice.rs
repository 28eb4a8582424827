//! The lattice model (MODEL.md §2): volume `e1` and shear `e2` on the nodes and shear `e3` on the
//! plaquette centres of a periodic `L x L` lattice, random cosine basins for `e2` and `e3`,
//! `V = B/2 e1^2 + A(e1) U2(e2) + U3(e3)`, and overdamped dynamics projected onto compatible
//! strains by [`Projector`]. The `k = 0` modes are the sample's uniform strains:
//!
//! ```text
//! d<e1>/dt = <f1>  (p enters here),   d<e3>/dt = <f3>,
//! strain control: d<e2>/dt = gd, stress = gd - <f2>;   stress control: d<e2>/dt = <f2> + sigma.
//! ```
//!
//! A step (per stage of the integrator): the forces, a band of rows per thread, feed the
//! projector's constraint and its transforms as they are made ([`Projector::multiplier`]); then,
//! row by row, the projected rates ([`Projector::correct_row`]) go into a one-row buffer and
//! straight into the increment, which lists the sites that left their basins; last, serially in
//! site order, those sites' basins are relocated (the only random draws).

use std::sync::Arc;

use rayon::prelude::*;

use crate::basins::BasinField;
use crate::forces::{self, SiteState};
use crate::integrator::Integrator;
use crate::params::{lattice_dt_bound, Drive, Dt, Material, ParamError, SystemSize};
use crate::projection::Projector;
use crate::real::{Precision, Real};
use crate::rng::{replica_rng, SolverRng, Stream};

mod state;
use crate::simd::sum16;

/// Validated parameters of a lattice run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LatticeParams {
    pub size: SystemSize,
    pub material: Material,
    pub drive: Drive,
    pub dt: Dt,
    pub integrator: Integrator,
    /// The precision of forces, rates and transforms (`f64` unless changed with
    /// [`LatticeParams::with_precision`]); a [`Lattice<R>`] sets it to its `R`.
    pub precision: Precision,
}

impl LatticeParams {
    /// Parameters in double precision.
    pub fn new(
        size: SystemSize,
        material: Material,
        drive: Drive,
        dt: f64,
        integrator: Integrator,
    ) -> Result<Self, ParamError> {
        let c = material.coupling;
        let dt = Dt::new(dt, lattice_dt_bound(c.b, c.alpha))?;
        Ok(Self { size, material, drive, dt, integrator, precision: Precision::F64 })
    }

    pub fn with_precision(self, precision: Precision) -> Self {
        Self { precision, ..self }
    }
}

/// How many threads a lattice step uses. The results are bit-identical for every choice: the
/// work is cut into rows and bands whose values do not depend on who computes them, sums are
/// taken per row and added in row order, and random draws happen in site order on one thread.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Parallelism {
    /// Everything on one thread (the default: a sweep runs one point per core).
    #[default]
    Serial,
    /// A pool of this many threads, owned by the lattice.
    Threads(std::num::NonZeroUsize),
}

impl Parallelism {
    pub fn threads(self) -> usize {
        match self {
            Self::Serial => 1,
            Self::Threads(n) => n.get(),
        }
    }
}

/// Why a lattice step could not be taken.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StepError {
    #[error("non-finite {field} at t = {t} (step {step}), site (i, j) = ({i}, {j})")]
    NonFinite { field: &'static str, t: f64, step: u64, i: usize, j: usize },
    #[error(
        "unstable integration at t = {t} (step {step}): {field} at site ({i}, {j}) moved by {moved:.3} in one step, more than its basin half-width {d:.3}; lower dt"
    )]
    Overshoot { field: &'static str, t: f64, step: u64, i: usize, j: usize, moved: f64, d: f64 },
}

/// What one step measured.
#[derive(Debug, Clone, Copy, Default)]
pub struct StepInfo {
    /// Macroscopic stress (measured under strain control, imposed under stress control).
    pub stress: f64,
    /// Rate of the mean shear strain `d<e2>/dt`.
    pub rate: f64,
    /// Basin jumps during the step, both components.
    pub jumps: u64,
}

/// The lattice and its state. `R` is the precision of the forces, rates and transforms
/// ([`Real`]); the state is `f64` either way.
pub struct Lattice<R: Real = f64> {
    params: LatticeParams,
    /// Strain fields `e1, e2, e3`, row-major `L x L`.
    pub e: [Vec<f64>; 3],
    pub basins2: BasinField,
    pub basins3: BasinField,
    /// Basin jumps per site since the start (both components).
    pub activity: Vec<u32>,
    /// Time elapsed.
    pub t: f64,
    /// Steps taken.
    pub steps: u64,
    /// Basin jumps since the start.
    pub jumps: u64,
    /// Means of `e1, e2, e3` after the last step.
    pub means: [f64; 3],
    /// While set, a strain that leaves its basin stays on the basin's periodic continuation (the
    /// forces are periodic in `e - e0` anyway): no jump, no new half-width drawn. Annealing sets
    /// it, so that moving the centres does not redraw the half-widths the steady state selected,
    /// and calls [`Lattice::wrap_basins`] after every step to bring each centre back to its
    /// strain's period. Not saved in snapshots: the scene that sets it sets it again on resume.
    pub periodic_basins: bool,
    rate: [Vec<R>; 3],
    /// Heun's second rate and predictor state; empty under Euler.
    rate2: [Vec<R>; 3],
    stage: [Vec<f64>; 3],
    projector: Projector<R>,
    rng: SolverRng,
    /// What each row's increment pass found, reused every step.
    scans: Vec<RowScan>,
    /// Per row, the sites whose shear strain left its basin in the last increment.
    leaving: Vec<Vec<u32>>,
    /// One row of projected rates per band of rows: the rates are made a row at a time where
    /// they are used, never stored whole (except Heun's first).
    row_rates: Vec<[Vec<R>; 3]>,
    /// The step runs inside this pool, so rayon never reaches for its global one; with one
    /// thread its parallel iterators run inline.
    pool: Arc<rayon::ThreadPool>,
}

impl<R: Real> std::fmt::Debug for Lattice<R> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let precision = R::NAME;
        f.debug_struct("Lattice")
            .field("params", &self.params)
            .field("precision", &precision)
            .field("t", &self.t)
            .finish_non_exhaustive()
    }
}

/// Writes the local forces of row `i` of state `e` into `out` (without the pressure, which is
/// uniform and enters through the mean).
fn force_row<R: Real>(
    m: &Material,
    e: &[Vec<f64>; 3],
    basins: (&BasinField, &BasinField),
    i: usize,
    out: [&mut [R]; 3],
) {
    let l = out[0].len();
    forces::local_forces(&m.coupling, row_state(e, basins, i * l..(i + 1) * l), out);
}

/// Sites `row` of the state `e` and its basins.
fn row_state<'a>(
    e: &'a [Vec<f64>; 3],
    (b2, b3): (&'a BasinField, &'a BasinField),
    row: std::ops::Range<usize>,
) -> SiteState<'a> {
    SiteState {
        e: e.each_ref().map(|e| &e[row.clone()]),
        e0: [&b2.e0[row.clone()], &b3.e0[row.clone()]],
        inv_d: [&b2.inv_d()[row.clone()], &b3.inv_d()[row.clone()]],
    }
}

/// What the vectorised pass over one row found.
#[derive(Debug, Clone, Copy, Default)]
struct RowScan {
    sums: [f64; 3],
    /// Some shear strain left its basin.
    leaves: bool,
    /// Some shear strain moved by more than its basin half-width: the signature of a `dt` above
    /// the stability bound.
    overshoot: bool,
}

crate::simd::dispatch! {
    /// `e += dt (rate + mean_rates)` over one row, with the row's sums and flags. Branch-free, so
    /// that it vectorises; `basins` are the `(e0, D)` of components 2 and 3.
    fn advance_row<R: Real>(
        e: [&mut [f64]; 3],
        rate: [&[R]; 3],
        dt: f64,
        mean_rates: [f64; 3],
        basins: [(&[f64], &[f64]); 2],
    ) -> RowScan => advance_row_body
}

#[inline(always)]
fn advance_row_body<R: Real>(
    e: [&mut [f64]; 3],
    rate: [&[R]; 3],
    dt: f64,
    mean_rates: [f64; 3],
    basins: [(&[f64], &[f64]); 2],
) -> RowScan {
    let [e1, e2, e3] = e;
    let n = e1.len();
    for (e, r) in e1.iter_mut().zip(&rate[0][..n]) {
        *e += dt * (r.get() + mean_rates[0]);
    }
    // Counts, not `bool`s: an `|=` of comparisons made the compiler pack every vector's mask
    // down to bytes, a third of this loop's time.
    let (mut leaving, mut overshooting) = (0u64, 0u64);
    for ((c, e), (e0, d)) in [(1, &mut *e2), (2, &mut *e3)].into_iter().zip(basins) {
        let (e, r, e0, d) = (&mut e[..n], &rate[c][..n], &e0[..n], &d[..n]);
        for s in 0..n {
            let de = dt * (r[s].get() + mean_rates[c]);
            let v = e[s] + de;
            e[s] = v;
            leaving += u64::from((v - e0[s]).abs() > d[s]);
            overshooting += u64::from(de.abs() > d[s]);
        }
    }
    let sums = [sum16(e1), sum16(e2), sum16(e3)];
    RowScan { sums, leaves: leaving > 0, overshoot: overshooting > 0 }
}

crate::simd::dispatch! {
    /// Appends to `out` the sites of a row whose shear strain `e[c]` lies outside its basin
    /// `(e0, D)` of `basins[c]`: a branch-free test of [`SCAN`] sites at a time, and a site by
    /// site search only in the blocks where one left. (At L = 1024 nearly every row has a site
    /// that left, and a scalar test of each site took 4 % of the step.)
    fn leaving_sites(e: [&[f64]; 2], basins: [(&[f64], &[f64]); 2], out: &mut Vec<u32>) => leaving_sites_body
}

/// The block of [`leaving_sites`].
const SCAN: usize = 16;

#[inline(always)]
fn leaving_sites_body(e: [&[f64]; 2], basins: [(&[f64], &[f64]); 2], out: &mut Vec<u32>) {
    let n = e[0].len();
    // Equal lengths up front let the compiler drop the bounds checks and vectorise.
    let [(e2, e0_2, d2), (e3, e0_3, d3)] = [0, 1].map(|c| (&e[c][..n], &basins[c].0[..n], &basins[c].1[..n]));
    let outside = |j: usize| u32::from((e2[j] - e0_2[j]).abs() > d2[j]) | u32::from((e3[j] - e0_3[j]).abs() > d3[j]);
    let whole = n - n % SCAN;
    for start in (0..whole).step_by(SCAN) {
        if (start..start + SCAN).map(outside).sum::<u32>() > 0 {
            out.extend((start..start + SCAN).filter(|&j| outside(j) != 0).map(|j| j as u32));
        }
    }
    out.extend((whole..n).filter(|&j| outside(j) != 0).map(|j| j as u32));
}

/// What one evaluation of the rates found: the forces' means, the uniform rates, the stress.
#[derive(Debug, Clone, Copy)]
struct Stage {
    force_means: [f64; 3],
    mean_rates: [f64; 3],
    stress: f64,
}

/// Which projected rates a step's increment uses, with the forces' means of the last
/// projection.
#[derive(Debug, Clone, Copy)]
enum Rates {
    /// The projection of the forces in `rate`.
    Euler { means: [f64; 3] },
    /// The average of `rate` (Heun's predictor rates, already projected) and the projection of
    /// the forces in `rate2`.
    Heun { means: [f64; 3] },
}

/// Where a row of a step's projected rates comes from.
struct RateSource<'a, R: Real> {
    projector: &'a Projector<R>,
    rate: &'a [Vec<R>; 3],
    rate2: &'a [Vec<R>; 3],
    rates: Rates,
}

impl<R: Real> RateSource<'_, R> {
    /// Row `i` of the rates into `out`.
    fn row(&self, i: usize, out: &mut [Vec<R>; 3]) {
        let l = out[0].len();
        fn row<R>(f: &[Vec<R>; 3], i: usize, l: usize) -> [&[R]; 3] {
            f.each_ref().map(|f| &f[i * l..(i + 1) * l])
        }
        let [o1, o2, o3] = out;
        match self.rates {
            Rates::Euler { means } => self.projector.correct_row(i, row(self.rate, i, l), means, [o1, o2, o3]),
            Rates::Heun { means } => {
                self.projector.correct_row(i, row(self.rate2, i, l), means, [&mut *o1, &mut *o2, &mut *o3]);
                for (o, r1) in [o1, o2, o3].into_iter().zip(row(self.rate, i, l)) {
                    o.iter_mut().zip(r1).for_each(|(o, &r1)| *o = R::of(0.5) * (r1 + *o));
                }
            }
        }
    }
}

/// Three zero fields (or rows) of `n` values.
fn zero_fields<R: Real>(n: usize) -> [Vec<R>; 3] {
    [vec![R::default(); n], vec![R::default(); n], vec![R::default(); n]]
}

impl<R: Real> Lattice<R> {
    /// Starts from `e = 0`, `e0 = 0`, random half-widths drawn from `seed`; serial.
    pub fn new(params: LatticeParams, seed: u64) -> Self {
        Self::with_parallelism(params, seed, Parallelism::Serial)
    }

    /// As [`Lattice::new`], stepping with `parallelism` threads (same results, bit for bit).
    ///
    /// Panics if the operating system refuses to start the threads.
    pub fn with_parallelism(params: LatticeParams, seed: u64, parallelism: Parallelism) -> Self {
        Self::replicas(params, seed, parallelism, 1).pop().expect("one replica")
    }

    /// `count` independent replicas of the point seeded `seed` (replica 0 is
    /// [`Lattice::with_parallelism`]'s lattice), sharing one pool of `parallelism` threads, so
    /// that a loop stepping them all inside [`Lattice::with_own_threads`] of any of them hands no
    /// work between threads.
    pub fn replicas(params: LatticeParams, seed: u64, parallelism: Parallelism, count: u32) -> Vec<Self> {
        let threads = parallelism.threads();
        let pool = Arc::new(
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .thread_name(|i| format!("lattice-{i}"))
                .build()
                .expect("could not start the lattice's threads"),
        );
        (0..count)
            .map(|r| Self::build(params, replica_rng(seed, Stream::Basins, r), threads, Arc::clone(&pool)))
            .collect()
    }

    fn build(params: LatticeParams, mut rng: SolverRng, threads: usize, pool: Arc<rayon::ThreadPool>) -> Self {
        let params = params.with_precision(R::PRECISION);
        let n = params.size.sites();
        let heun = params.integrator == Integrator::Heun;
        let basins2 = BasinField::new(n, &mut rng);
        let basins3 = BasinField::new(n, &mut rng);
        Self {
            params,
            e: zero_fields(n),
            basins2,
            basins3,
            activity: vec![0; n],
            t: 0.0,
            steps: 0,
            jumps: 0,
            means: [0.0; 3],
            periodic_basins: false,
            rate: zero_fields(n),
            rate2: if heun { zero_fields(n) } else { Default::default() },
            stage: if heun { zero_fields(n) } else { Default::default() },
            projector: Projector::new(params.size, threads),
            rng,
            scans: vec![RowScan::default(); params.size.get()],
            leaving: vec![Vec::new(); params.size.get()],
            row_rates: (0..threads).map(|_| zero_fields(params.size.get())).collect(),
            pool,
        }
    }

    pub fn params(&self) -> &LatticeParams {
        &self.params
    }

    /// Changes the drive (e.g. to stop straining); the time step bound does not depend on it.
    pub fn set_drive(&mut self, drive: Drive) {
        self.params.drive = drive;
    }

    /// Changes the time step (a [`Dt`] is checked against a bound when made).
    pub fn set_dt(&mut self, dt: Dt) {
        self.params.dt = dt;
    }

    pub fn size(&self) -> usize {
        self.params.size.get()
    }

    /// Forces of `state` into `out` and the multiplier of their projection. Returns the forces'
    /// means (with which [`Projector::correct_row`] makes the projected rates from `out`), the
    /// uniform rates and the stress, or `None` if any force was not finite.
    fn forces_and_multiplier(
        projector: &mut Projector<R>,
        params: &LatticeParams,
        state: &[Vec<f64>; 3],
        basins: (&BasinField, &BasinField),
        out: &mut [Vec<R>; 3],
    ) -> Option<Stage> {
        let [o1, o2, o3] = out;
        let f = projector.multiplier([o1, o2, o3], |i, row| force_row(&params.material, state, basins, i, row));
        if f.iter().any(|m| !m.is_finite()) {
            return None;
        }
        let p = params.material.p;
        let (mean_rates, stress) = match params.drive {
            Drive::Strain { gd } => ([f[0] - p, gd, f[2]], gd - f[1]),
            Drive::Stress { sigma } => ([f[0] - p, f[1] + sigma, f[2]], sigma),
        };
        Some(Stage { force_means: f, mean_rates, stress })
    }

    fn locate_non_finite(&self) -> StepError {
        let l = self.size();
        for (c, name) in ["e1", "e2", "e3"].iter().enumerate() {
            if let Some(s) = self.e[c].iter().position(|x| !x.is_finite()) {
                return StepError::NonFinite { field: name, t: self.t, step: self.steps, i: s / l, j: s % l };
            }
        }
        StepError::NonFinite { field: "force", t: self.t, step: self.steps, i: 0, j: 0 }
    }

    /// Advances one step of `dt`.
    ///
    /// The step runs on the lattice's own threads. Called from any other thread it hands the
    /// step to them and waits, which costs a wake-up each way (measured: 16 % of a step at
    /// L = 128, 41 % at L = 64); run a loop of steps inside [`Lattice::with_own_threads`] to pay
    /// that once.
    pub fn step(&mut self) -> Result<StepInfo, StepError> {
        let pool = Arc::clone(&self.pool);
        pool.install(|| self.step_in_pool())
    }

    /// Runs `f` on the lattice's own threads (the first of them), so that every
    /// [`Lattice::step`] it makes runs where it is called, with no hand-off between threads.
    pub fn with_own_threads<T: Send>(self, f: impl FnOnce(Self) -> T + Send) -> T {
        let pool = Arc::clone(&self.pool);
        pool.install(move || f(self))
    }

    /// [`Lattice::with_own_threads`] for replicas made by [`Lattice::replicas`], which share
    /// their pool.
    pub fn replicas_with_own_threads<T: Send>(replicas: Vec<Self>, f: impl FnOnce(Vec<Self>) -> T + Send) -> T {
        let pool = Arc::clone(&replicas.first().expect("at least one replica").pool);
        pool.install(move || f(replicas))
    }

    fn step_in_pool(&mut self) -> Result<StepInfo, StepError> {
        let dt = self.params.dt.get();
        let basins = (&self.basins2, &self.basins3);
        let first = Self::forces_and_multiplier(&mut self.projector, &self.params, &self.e, basins, &mut self.rate)
            .ok_or_else(|| self.locate_non_finite())?;
        let (rates, mean_rates, stress) = match self.params.integrator {
            Integrator::Euler => (Rates::Euler { means: first.force_means }, first.mean_rates, first.stress),
            Integrator::Heun => {
                self.predict(dt, &first);
                let basins = (&self.basins2, &self.basins3);
                let second = Self::forces_and_multiplier(
                    &mut self.projector,
                    &self.params,
                    &self.stage,
                    basins,
                    &mut self.rate2,
                )
                .ok_or_else(|| self.locate_non_finite())?;
                let mean_rates = [0, 1, 2].map(|c| 0.5 * (first.mean_rates[c] + second.mean_rates[c]));
                (Rates::Heun { means: second.force_means }, mean_rates, 0.5 * (first.stress + second.stress))
            }
        };
        let jumps = self.apply_increment(dt, rates, mean_rates)?;
        self.t += dt;
        self.steps += 1;
        Ok(StepInfo { stress, rate: mean_rates[1], jumps })
    }

    /// Rows per band of the row passes: one band per thread (each with its row of rates).
    fn band_rows(&self) -> usize {
        self.size().div_ceil(self.row_rates.len())
    }

    /// Heun's predictor: replaces the forces in `rate` by their projected rates and sets
    /// `stage = e + dt (rate + mean rates)`, a band of rows per thread.
    fn predict(&mut self, dt: f64, first: &Stage) {
        let l = self.size();
        let band = self.band_rows();
        let (projector, e) = (&self.projector, &self.e);
        let [r1, r2, r3] = &mut self.rate;
        let [s1, s2, s3] = &mut self.stage;
        r1.par_chunks_mut(band * l)
            .zip(r2.par_chunks_mut(band * l))
            .zip(r3.par_chunks_mut(band * l))
            .zip(s1.par_chunks_mut(band * l).zip(s2.par_chunks_mut(band * l)).zip(s3.par_chunks_mut(band * l)))
            .zip(self.row_rates.par_iter_mut())
            .enumerate()
            .for_each(|(b, ((((r1, r2), r3), ((s1, s2), s3)), buf))| {
                let rows = r1.chunks_exact_mut(l).zip(r2.chunks_exact_mut(l)).zip(r3.chunks_exact_mut(l));
                let stages = s1.chunks_exact_mut(l).zip(s2.chunks_exact_mut(l)).zip(s3.chunks_exact_mut(l));
                for (k, (((r1, r2), r3), ((s1, s2), s3))) in rows.zip(stages).enumerate() {
                    let i = b * band + k;
                    let [b1, b2, b3] = buf;
                    projector.correct_row(i, [&*r1, &*r2, &*r3], first.force_means, [b1, b2, b3]);
                    for (c, (r, st)) in [r1, r2, r3].into_iter().zip([s1, s2, s3]).enumerate() {
                        r.copy_from_slice(&buf[c]);
                        let (m, e) = (first.mean_rates[c], &e[c][i * l..(i + 1) * l]);
                        for ((st, e), r) in st.iter_mut().zip(e).zip(&*r) {
                            *st = e + dt * (r.get() + m);
                        }
                    }
                }
            });
    }

    /// `e += dt (rate + mean_rates)`, basins relocated, jumps counted, means updated.
    ///
    /// A vectorised pass per row makes the row's projected rates, moves the strains and only
    /// flags rows where a strain left its basin; the relocations, which draw random numbers,
    /// then run over the flagged rows in site order, so the draws do not depend on how the rows
    /// were scheduled.
    fn apply_increment(&mut self, dt: f64, rates: Rates, mean_rates: [f64; 3]) -> Result<u64, StepError> {
        let l = self.size();
        let band = self.band_rows();
        let (b2, b3) = (&self.basins2, &self.basins3);
        let source = RateSource { projector: &self.projector, rate: &self.rate, rate2: &self.rate2, rates };
        let [e1, e2, e3] = &mut self.e;
        e1.par_chunks_mut(band * l)
            .zip(e2.par_chunks_mut(band * l))
            .zip(e3.par_chunks_mut(band * l))
            .zip(self.scans.par_chunks_mut(band).zip(self.leaving.par_chunks_mut(band)))
            .zip(self.row_rates.par_iter_mut())
            .enumerate()
            .for_each(|(b, ((((e1, e2), e3), (scans, leaving)), buf))| {
                let rows = e1.chunks_exact_mut(l).zip(e2.chunks_exact_mut(l)).zip(e3.chunks_exact_mut(l));
                for (k, ((((e1, e2), e3), scan), leaving)) in rows.zip(scans).zip(leaving).enumerate() {
                    let i = b * band + k;
                    source.row(i, buf);
                    let row = i * l..(i + 1) * l;
                    let basins = [b2, b3].map(|b| (&b.e0[row.clone()], &b.d()[row.clone()]));
                    *scan = advance_row([e1, e2, e3], buf.each_ref().map(|r| &r[..]), dt, mean_rates, basins);
                    // The few sites that left, found while the row is in cache.
                    leaving.clear();
                    if scan.leaves {
                        leaving_sites([e2, e3], basins, leaving);
                    }
                }
            });
        let mut sums = [0.0; 3];
        let mut jumps = 0u64;
        for i in 0..l {
            let scan = self.scans[i];
            if scan.overshoot {
                return Err(self.overshoot_in(i, rates, dt, mean_rates));
            }
            if scan.leaves && !self.periodic_basins {
                jumps += self.relocate_row(i);
            }
            for (sum, row_sum) in sums.iter_mut().zip(scan.sums) {
                *sum += row_sum;
            }
        }
        let inv = 1.0 / (l * l) as f64;
        self.means = sums.map(|x| x * inv);
        self.jumps += jumps;
        Ok(jumps)
    }

    /// Relocates the basins of the sites of row `i` whose strain left them, in site order.
    fn relocate_row(&mut self, i: usize) -> u64 {
        let l = self.size();
        let mut jumps = 0u64;
        for &j in &self.leaving[i] {
            let s = i * l + j as usize;
            let mut site_jumps = 0;
            for (e, basin) in [(self.e[1][s], &mut self.basins2), (self.e[2][s], &mut self.basins3)] {
                // A component still inside its basin makes no jump and draws nothing.
                site_jumps += basin.relocate(s, e, &mut self.rng);
            }
            self.activity[s] += site_jumps;
            jumps += u64::from(site_jumps);
        }
        jumps
    }

    /// The first site of row `i` whose shear moved by more than its basin half-width.
    fn overshoot_in(&self, i: usize, rates: Rates, dt: f64, mean_rates: [f64; 3]) -> StepError {
        let l = self.size();
        let mut rate = zero_fields(l);
        RateSource { projector: &self.projector, rate: &self.rate, rate2: &self.rate2, rates }.row(i, &mut rate);
        let overshoot = |j: usize| {
            let s = i * l + j;
            [(1, &self.basins2), (2, &self.basins3)].into_iter().find_map(|(c, basin)| {
                let moved = (dt * (rate[c][j].get() + mean_rates[c])).abs();
                let field = if c == 1 { "e2" } else { "e3" };
                let (t, step, d) = (self.t, self.steps, basin.d()[s]);
                (moved > d).then_some(StepError::Overshoot { field, t, step, i, j, moved, d })
            })
        };
        (0..l).find_map(overshoot).expect("advance_row flagged an overshoot in this row")
    }

    /// Bytes held by the lattice's buffers: state, basins, activity, rates (and Heun's stage),
    /// per-row scans and leaving sites, the rows of rates and the projector's spectra and
    /// scratch. Excludes the FFT plans' twiddles (O(L)) and the thread stacks.
    pub fn buffer_bytes(&self) -> usize {
        let f64s = |v: &[Vec<f64>]| v.iter().map(|x| x.len() * std::mem::size_of::<f64>()).sum::<usize>();
        let rates = |v: &[Vec<R>]| v.iter().map(|x| x.len() * std::mem::size_of::<R>()).sum::<usize>();
        let basins = self.basins2.buffer_bytes() + self.basins3.buffer_bytes();
        f64s(&self.e)
            + basins
            + self.activity.len() * std::mem::size_of::<u32>()
            + rates(&self.rate)
            + rates(&self.rate2)
            + f64s(&self.stage)
            + self.scans.len() * std::mem::size_of::<RowScan>()
            + self.leaving.iter().map(|v| v.capacity() * std::mem::size_of::<u32>()).sum::<usize>()
            + self.row_rates.iter().map(|r| rates(r)).sum::<usize>()
            + self.projector.buffer_bytes()
    }

    /// Moves every basin centre by whole periods of its cosine, keeping its half-width, until it
    /// contains its strain ([`BasinField::wrap`]); returns the periods crossed, which count as
    /// activity. Neither the energy nor the forces change. Used with
    /// [`Lattice::periodic_basins`].
    pub fn wrap_basins(&mut self) -> u64 {
        let mut periods = 0u64;
        for (c, basin) in [(1, &mut self.basins2), (2, &mut self.basins3)] {
            for s in 0..self.e[c].len() {
                let n = basin.wrap(s, self.e[c][s]);
                self.activity[s] += n;
                periods += u64::from(n);
            }
        }
        self.jumps += periods;
        periods
    }

    /// Mean local energy per site, `<B/2 e1^2 + A(e1) U2(e2) + U3(e3)>` (no pressure work), in
    /// `f64` whatever `R`: row sums ([`forces::row_energy`], the force polynomials, to a few ulp
    /// of libm) on the lattice's threads, added in row order.
    pub fn energy(&self) -> f64 {
        let (l, c) = (self.size(), self.params.material.coupling);
        let basins = (&self.basins2, &self.basins3);
        let row_energy = |i: usize| forces::row_energy(&c, row_state(&self.e, basins, i * l..(i + 1) * l));
        let rows: Vec<f64> = self.pool.install(|| (0..l).into_par_iter().map(row_energy).collect());
        rows.iter().sum::<f64>() / (l * l) as f64
    }

    /// Local (unprojected) forces of the current state, computed in `R`, for tests and
    /// diagnostics.
    pub fn local_forces(&self) -> [Vec<f64>; 3] {
        let l = self.size();
        let mut out = zero_fields::<R>(l * l);
        let [o1, o2, o3] = &mut out;
        let basins = (&self.basins2, &self.basins3);
        for (i, ((o1, o2), o3)) in
            o1.chunks_exact_mut(l).zip(o2.chunks_exact_mut(l)).zip(o3.chunks_exact_mut(l)).enumerate()
        {
            force_row(&self.params.material, &self.e, basins, i, [o1, o2, o3]);
        }
        out.map(|f| f.into_iter().map(R::get).collect())
    }

    /// The imposed (strain control) or accumulated (stress control) mean shear strain.
    pub fn strain(&self) -> f64 {
        self.means[1]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::basins;
    use crate::projection::reference;
    use proptest::prelude::*;

    fn lattice(l: i64, alpha: f64, b: f64, gd: f64, seed: u64) -> Lattice {
        lattice_in(l, alpha, b, gd, seed)
    }

    fn lattice_in<R: Real>(l: i64, alpha: f64, b: f64, gd: f64, seed: u64) -> Lattice<R> {
        let m = Material::new(alpha, b, 0.0).unwrap();
        let p = LatticeParams::new(SystemSize::new(l).unwrap(), m, Drive::strain(gd).unwrap(), 0.01, Integrator::Euler)
            .unwrap();
        Lattice::new(p, seed)
    }

    fn run_strain<R: Real>(lat: &mut Lattice<R>, strain: f64) {
        while lat.strain() < strain {
            lat.step().unwrap();
        }
    }

    proptest! {
        #[test]
        fn lattice_forces_are_minus_the_gradient(seed in 0u64..1000, alpha in -1.0f64..1.0, b in 0.1f64..10.0,
                                                 site in 0usize..16, comp in 0usize..3, amp in 0.0f64..0.4) {
            let mut lat = lattice(4, alpha, b, 0.1, seed);
            for c in 0..3 {
                for (s, e) in lat.e[c].iter_mut().enumerate() {
                    *e = amp * (((s * 7 + c * 3) % 11) as f64 / 11.0 - 0.5);
                }
            }
            let f = lat.local_forces();
            let h = 1e-6;
            let n = 16.0;
            let e0 = lat.e[comp][site];
            lat.e[comp][site] = e0 + h;
            let up = lat.energy();
            lat.e[comp][site] = e0 - h;
            let down = lat.energy();
            lat.e[comp][site] = e0;
            let fd = -(up - down) * n / (2.0 * h);
            prop_assert!((fd - f[comp][site]).abs() < 1e-5 * (1.0 + fd.abs()), "comp {comp}: {} vs fd {fd}", f[comp][site]);
        }
    }

    /// The dispatched increment row gives the baseline's bits and flags under every vector copy.
    #[test]
    fn every_vector_copy_of_the_increment_gives_the_same_bits() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        let n = 45;
        let mut v = |lo: f64, hi: f64| (0..n).map(|_| rng.gen_range(lo..hi)).collect::<Vec<f64>>();
        let e = [v(-1.0, 1.0), v(-3.0, 3.0), v(-3.0, 3.0)];
        let rate = [v(-10.0, 10.0), v(-10.0, 10.0), v(-10.0, 10.0)];
        let (e0, d) = ([v(-3.0, 3.0), v(-3.0, 3.0)], [v(0.5, 1.0), v(0.5, 1.0)]);
        let advance = || {
            let mut e = e.clone();
            let basins = [(&e0[0][..], &d[0][..]), (&e0[1][..], &d[1][..])];
            let scan = advance_row(
                e.each_mut().map(|x| &mut x[..]),
                rate.each_ref().map(|x| &x[..]),
                0.01,
                [0.1, 0.2, -0.3],
                basins,
            );
            let bits = e.map(|x| x.iter().map(|v| v.to_bits()).collect::<Vec<u64>>());
            (bits, scan.sums.map(f64::to_bits), scan.leaves, scan.overshoot)
        };
        crate::simd::assert_same_under_every_isa(advance, |a, b| a == b);
        assert!(advance().2, "the test rows have strains outside their basins");
    }

    /// The dispatched search for the sites that left finds exactly those outside their basins,
    /// in site order, under every vector copy, for rows with and without a partial block.
    #[test]
    fn leaving_sites_are_exactly_those_outside_their_basins() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        for n in [4, 16, 45, 64] {
            let mut v = |lo: f64, hi: f64| (0..n).map(|_| rng.gen_range(lo..hi)).collect::<Vec<f64>>();
            // Offsets mostly inside the basin (|x| < 0.5 <= D), a few outside.
            let (e0, d) = ([v(-3.0, 3.0), v(-3.0, 3.0)], [v(0.5, 1.0), v(0.5, 1.0)]);
            let x = [v(-0.5, 0.5), v(-0.5, 0.5)];
            let mut e = [0, 1].map(|c| (0..n).map(|j| e0[c][j] + x[c][j]).collect::<Vec<f64>>());
            for j in (0..n).step_by(7) {
                e[j % 2][j] = e0[j % 2][j] + 1.5 * d[j % 2][j] * if j % 3 == 0 { -1.0 } else { 1.0 };
            }
            let basins = [(&e0[0][..], &d[0][..]), (&e0[1][..], &d[1][..])];
            let found = || {
                let mut out = Vec::new();
                leaving_sites([&e[0], &e[1]], basins, &mut out);
                out
            };
            crate::simd::assert_same_under_every_isa(found, |a, b| a == b);
            let outside = |c: usize, j: usize| (e[c][j] - e0[c][j]).abs() > d[c][j];
            let want: Vec<u32> = (0..n).filter(|&j| outside(0, j) || outside(1, j)).map(|j| j as u32).collect();
            assert_eq!(found(), want, "n = {n}");
            assert!(!want.is_empty() && want.len() < n, "n = {n}: some sites left, some stayed");
        }
    }

    /// The energy with libm's `cos` and `tanh`, site by site.
    fn reference_energy(lat: &Lattice) -> f64 {
        let c = lat.params().material.coupling;
        let [e1, e2, e3] = &lat.e;
        let (b2, b3) = (&lat.basins2, &lat.basins3);
        let total: f64 = (0..e1.len())
            .map(|s| {
                let u2 = basins::energy(e2[s] - b2.e0[s], b2.d()[s]);
                let u3 = basins::energy(e3[s] - b3.e0[s], b3.d()[s]);
                0.5 * c.b * e1[s] * e1[s] + c.amplitude(e1[s]) * u2 + u3
            })
            .sum();
        total / e1.len() as f64
    }

    #[test]
    fn fast_energy_matches_the_libm_twin() {
        let mut lat = lattice(24, 0.6, 4.0, 0.5, 2);
        run_strain(&mut lat, 1.5);
        assert!(lat.jumps > 0, "the comparison should cover relocated basins");
        let (fast, slow) = (lat.energy(), reference_energy(&lat));
        eprintln!(
            "measured: energy {fast} against libm {slow}, relative difference {:.1e}",
            (fast - slow).abs() / slow
        );
        assert!((fast - slow).abs() <= 1e-14 * slow, "{fast} vs {slow}");
    }

    /// The libm twin of the vectorised force loop.
    fn reference_forces(lat: &Lattice) -> [Vec<f64>; 3] {
        let c = lat.params.material.coupling;
        let [e1, e2, e3] = &lat.e;
        let (b2, b3) = (&lat.basins2, &lat.basins3);
        let mut out = [vec![0.0; e1.len()], vec![0.0; e1.len()], vec![0.0; e1.len()]];
        for s in 0..e1.len() {
            let (u2, f2) = basins::energy_and_force(e2[s] - b2.e0[s], b2.d()[s]);
            let (amp, slope) = c.amplitude_and_slope(e1[s]);
            out[0][s] = -c.b * e1[s] + slope * u2;
            out[1][s] = amp * f2;
            out[2][s] = basins::force(e3[s] - b3.e0[s], b3.d()[s]);
        }
        out
    }

    #[test]
    fn fast_forces_match_the_libm_twin() {
        // alpha = 0 takes the force loop's uncoupled path.
        for alpha in [0.4, 0.0] {
            let mut lat = lattice(16, alpha, 4.0, 0.1, 12);
            run_strain(&mut lat, 1.0);
            assert!(lat.jumps > 0);
            let (fast, slow) = (lat.local_forces(), reference_forces(&lat));
            for c in 0..3 {
                let worst = fast[c].iter().zip(&slow[c]).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
                assert!(worst < 1e-13, "alpha {alpha}, component {c}: {worst:e}");
            }
        }
    }

    fn rate_and_strain_residuals<R: Real>() -> (f64, f64) {
        let mut lat = lattice_in::<R>(8, 0.3, 4.0, 0.1, 3);
        run_strain(&mut lat, 0.5);
        assert!(lat.jumps > 0, "no plastic events in 0.5 strain");
        let strain = reference::residual([&lat.e[0], &lat.e[1], &lat.e[2]], 8);
        // The increment of one step is compatible.
        let before = lat.e.clone();
        lat.step().unwrap();
        let de = [0, 1, 2].map(|c| lat.e[c].iter().zip(&before[c]).map(|(a, b)| a - b).collect::<Vec<f64>>());
        (reference::residual([&de[0], &de[1], &de[2]], 8), strain)
    }

    #[test]
    fn the_rate_is_compatible_and_the_strain_stays_compatible() {
        let (rate, strain) = rate_and_strain_residuals::<f64>();
        assert!(rate < 1e-12 && strain < 1e-12, "f64 residuals: rate {rate:e}, strain {strain:e}");
        let (rate, strain) = rate_and_strain_residuals::<f32>();
        eprintln!("measured: f32 rates, relative residual of the rate {rate:.1e}, of the strain {strain:.1e}");
        // The rate is a small difference of forces of size pi / D, each rounded to f32.
        assert!(rate < 3e-5 && strain < 1e-5, "f32 residuals: rate {rate:e}, strain {strain:e}");
    }

    #[test]
    fn energy_never_increases_at_zero_rate() {
        energy_never_increases::<f64>(1e-12);
        energy_never_increases::<f32>(1e-6);
    }

    fn energy_never_increases<R: Real>(tolerance: f64) {
        for integrator in [Integrator::Euler, Integrator::Heun] {
            let mut params = *lattice(16, 0.4, 4.0, 0.1, 9).params();
            params.integrator = integrator;
            let mut lat = Lattice::<R>::new(params, 9);
            run_strain(&mut lat, 1.0);
            lat.set_drive(Drive::Strain { gd: 0.0 });
            let first = lat.energy();
            let mut last = first;
            let mut largest_rise = f64::NEG_INFINITY;
            for step in 0..3000 {
                lat.step().unwrap();
                let e = lat.energy();
                largest_rise = largest_rise.max(e - last);
                assert!(
                    e <= last + tolerance * last.abs(),
                    "{integrator:?}: energy rose at step {step}: {last} -> {e}"
                );
                last = e;
            }
            eprintln!(
                "measured: {integrator:?} {} relaxation {first:.4} -> {last:.4}, largest step change {largest_rise:.2e}",
                R::NAME
            );
        }
    }

    #[test]
    fn alpha_zero_leaves_mean_volume_at_round_off() {
        mean_volume_at_alpha_zero::<f64>(1e-13);
        mean_volume_at_alpha_zero::<f32>(1e-6);
    }

    fn mean_volume_at_alpha_zero<R: Real>(bound: f64) {
        let mut lat = lattice_in::<R>(16, 0.0, 4.0, 0.1, 4);
        let mut worst = 0.0f64;
        while lat.strain() < 2.0 {
            lat.step().unwrap();
            worst = worst.max(lat.means[0].abs());
        }
        assert!(lat.jumps > 100, "only {} jumps", lat.jumps);
        // Local e1 is not zero (the constraint couples it to plastic shear), its mean is.
        let spread = lat.e[0].iter().map(|x| x.abs()).fold(0.0, f64::max);
        assert!(spread > 1e-3, "local e1 should respond: {spread}");
        eprintln!(
            "measured: {} max |<e1>| over strain 2 at alpha = 0: {worst:.2e} (local max |e1| {spread:.3})",
            R::NAME
        );
        assert!(worst < bound, "mean e1 drifted to {worst:e}");
    }

    #[test]
    fn dilates_in_flow_at_positive_alpha() {
        let mut lat = lattice(32, 0.3, 4.0, 0.1, 5);
        run_strain(&mut lat, 1.0);
        let (mut e1, mut n) = (0.0, 0);
        while lat.strain() < 2.0 {
            lat.step().unwrap();
            e1 += lat.means[0];
            n += 1;
        }
        let e1 = e1 / n as f64;
        assert!(e1 > 0.01, "<e1> = {e1}");
        assert!(lat.e.iter().flatten().all(|x| x.is_finite()));
    }

    #[test]
    fn a_non_finite_value_stops_the_run_saying_where() {
        let mut lat = lattice(8, 0.2, 4.0, 0.1, 1);
        lat.step().unwrap();
        lat.e[0][3 * 8 + 5] = f64::NAN;
        let err = lat.step().unwrap_err();
        assert_eq!(err, StepError::NonFinite { field: "e1", t: lat.t, step: 1, i: 3, j: 5 });
        assert!(err.to_string().contains("site (i, j) = (3, 5)"), "{err}");
    }

    #[test]
    fn same_seed_same_bits() {
        let mut a = lattice(16, 0.2, 4.0, 0.1, 77);
        let mut b = lattice(16, 0.2, 4.0, 0.1, 77);
        let mut c = lattice(16, 0.2, 4.0, 0.1, 78);
        for _ in 0..500 {
            a.step().unwrap();
            b.step().unwrap();
            c.step().unwrap();
        }
        assert_eq!(a.e, b.e);
        assert_eq!(a.basins2.e0, b.basins2.e0);
        assert_ne!(a.e, c.e);
    }

    #[test]
    fn thread_count_does_not_change_bits() {
        thread_count_does_not_change_bits_in::<f64>();
        thread_count_does_not_change_bits_in::<f32>();
    }

    fn thread_count_does_not_change_bits_in<R: Real>() {
        let p = *lattice(32, 0.3, 4.0, 1.0, 5).params();
        let two = Parallelism::Threads(std::num::NonZeroUsize::new(2).unwrap());
        let three = Parallelism::Threads(std::num::NonZeroUsize::new(3).unwrap());
        let mut runs: Vec<Lattice<R>> =
            [Parallelism::Serial, two, three].map(|par| Lattice::with_parallelism(p, 21, par)).into();
        for lat in &mut runs {
            for _ in 0..150 {
                lat.step().unwrap();
            }
        }
        assert!(runs[0].jumps > 0, "the comparison should cover basin jumps");
        for lat in &runs[1..] {
            assert_eq!(lat.e, runs[0].e);
            assert_eq!(lat.basins2.e0, runs[0].basins2.e0);
            assert_eq!(lat.basins3.d(), runs[0].basins3.d());
            assert_eq!(lat.activity, runs[0].activity);
            assert_eq!(lat.means, runs[0].means);
        }
    }

    #[test]
    fn a_step_above_the_bound_is_caught_by_its_signature() {
        // dt = 0.2 makes the stiff basin bottoms overshoot: refused up front, and caught at run
        // time when forced past validation.
        let m = Material::new(0.0, 4.0, 0.0).unwrap();
        let size = SystemSize::new(16).unwrap();
        assert!(LatticeParams::new(size, m, Drive::Strain { gd: 0.1 }, 0.2, Integrator::Euler).is_err());
        let params = LatticeParams {
            size,
            material: m,
            drive: Drive::Strain { gd: 0.1 },
            dt: Dt::beyond_bound_for_measurement(0.2),
            integrator: Integrator::Euler,
            precision: Precision::F64,
        };
        let mut lat: Lattice = Lattice::new(params, 1);
        let err = (0..10_000).find_map(|_| lat.step().err()).expect("instability must be detected");
        assert!(matches!(err, StepError::Overshoot { .. }), "{err}");
    }

    /// Eshelby: at alpha = 0 with every stiffness equal (`D = 1`, `B = pi^2`), a small slip
    /// `e0_2 = s` at one site relaxes to the compatible projection of the eigenstrain, whose e2
    /// part is `s (1/2 + 2 X^2 Y^2 / (X^2 + Y^2)^2)` in Fourier space (X = qx, Y = qy): the lattice
    /// kernel `-4 X^2 Y^2 / (X^2 + Y^2)^2` up to sign, normalisation and a local term.
    #[test]
    fn single_slip_gives_the_eshelby_quadrupole() {
        let l = 32usize;
        let pi2 = std::f64::consts::PI.powi(2);
        let m = Material::new(0.0, pi2, 0.0).unwrap();
        let params = LatticeParams::new(
            SystemSize::new(l as i64).unwrap(),
            m,
            Drive::Strain { gd: 0.0 },
            0.02,
            Integrator::Euler,
        )
        .unwrap();
        let mut lat: Lattice = Lattice::new(params, 1);
        lat.basins2.set_half_widths(1.0);
        lat.basins3.set_half_widths(1.0);
        let slip = 1e-3;
        let origin = (l / 2) * l + l / 2;
        lat.basins2.e0[origin] = slip;
        for _ in 0..4000 {
            lat.step().unwrap();
        }
        // Analytic response on the lattice, by direct DFT.
        let mut spec = vec![rustfft::num_complex::Complex64::default(); l * l];
        for ix in 0..l {
            for iy in 0..l {
                let c = crate::projection::constraint(l, ix, iy);
                if c.inv_norm == 0.0 {
                    continue;
                }
                let (x2, y2) = (c.a1 + c.a2, c.a1 - c.a2); // 2 qx^2, 2 qy^2
                let kernel = 0.5 + 0.5 * x2 * y2 / (c.a1 * c.a1);
                let phase = -2.0 * std::f64::consts::PI * ((ix + iy) * (l / 2) % l) as f64 / l as f64;
                spec[ix * l + iy] = rustfft::num_complex::Complex64::from_polar(slip * kernel, phase);
            }
        }
        let expect = reference::idft(&spec, l);
        let worst = lat.e[1].iter().zip(&expect).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        eprintln!("measured: relaxed e2 vs analytic kernel, max diff {:.2e} of the slip", worst / slip);
        assert!(worst < 1e-3 * slip, "relaxed e2 differs from the kernel by {worst:e}");
        // The far field is a cos(4 theta) quadrupole: same sign along both axes, opposite on the
        // diagonals, and its cos 4 theta harmonic dominates on a ring.
        let at = |dx: i64, dy: i64| lat.e[1][((l as i64 / 2 + dx) as usize) * l + (l as i64 / 2 + dy) as usize];
        for r in [3, 4, 6] {
            let (ax, ay, d1, d2) = (at(r, 0), at(0, r), at(r, r), at(r, -r));
            assert!(ax * ay > 0.0 && d1 * d2 > 0.0 && ax * d1 < 0.0, "r={r}: {ax} {ay} {d1} {d2}");
        }
        let (mut c4, mut c2, mut s4) = (0.0, 0.0, 0.0);
        for dx in -8i64..=8 {
            for dy in -8i64..=8 {
                let r = ((dx * dx + dy * dy) as f64).sqrt();
                if !(4.0..=8.0).contains(&r) {
                    continue;
                }
                let th = (dy as f64).atan2(dx as f64);
                let v = at(dx, dy);
                c4 += v * (4.0 * th).cos();
                s4 += v * (4.0 * th).sin();
                c2 += v * (2.0 * th).cos();
            }
        }
        assert!(c4.abs() > 10.0 * s4.abs() && c4.abs() > 10.0 * c2.abs(), "c4 {c4} s4 {s4} c2 {c2}");
    }
}
