//! Annealed samples (Fig. 8-10): a steady state at the loading rate (run until it is detected,
//! or for a given `prep_strain`), then annealing at zero applied stress with
//! `de0/dt = D lap(e0)` for the basin centres of e2 and e3 while the strains relax, optionally
//! finished at the paper's long-annealing limit (e0 uniform, then a relaxation), then loading at
//! the same rate.
//!
//! The annealing reshapes the basins; it draws no new disorder. While it runs, a strain that
//! leaves its basin (its centre diffused away, or the strain relaxed out) moves to the
//! neighbouring period of the same cosine: the centre moves by `2 D` towards the strain and keeps
//! its half-width `D` (`Lattice::periodic_basins`, then `Lattice::wrap_basins` after every step),
//! where a jump in flow would draw a new `D`. The half-widths are what the steady state selected
//! (it keeps sites in the narrow, strong basins, whose largest force `pi / D` holds its stress);
//! redrawing them, 15-20 times per site in a default anneal at L = 64, made a fresh, weaker sample
//! with no overshoot at alpha = 0. Keeping them, a long anneal heads for the uniform limit, which
//! keeps them too, and with the limit applied the loading no longer depends on the anneal before
//! it.
//!
//! Reports the flow stress of the steady state prepared (`sigma_flow`, `e1_flow`, with errors and
//! how it converged), the energy, jumps and mean half-width at each stage, the stress-strain
//! curve of the loading (the series, strain from the loading start), the stress peak (smoothed:
//! [`peak::smoothed_peak`]), the plateau at the end of the loading, the overshoot over the flow
//! stress (the loading of strain 1 is far too short to reach steady state again, so its end is not
//! the reference), the accumulated-strain maps of windows A (ending at the
//! peak), B (starting at it) and C (the last), the e1 map after C and its change over the loading,
//! and two shear-band widths against strain since the peak, each with its power-law exponent: the
//! participation of the plastic activity since the peak ([`band::band_width`], scattered events
//! included) and the strip across the band that carries the strain since the peak
//! ([`band::strip_width`]).

use super::averaging::Averager;
use super::Fields;
use super::{activity_since, scaled_difference};
use crate::analysis::{band, fit, peak};
use crate::lattice::Lattice;
use crate::observe::Observer;
use crate::outcome::{Curve, FieldMap, Scalar, SceneResult};
use crate::params::Drive;
use crate::real::Real;
use crate::scenes::runner::{steps_for, Dynamics, Nothing, Resume, RunError, Runner, Sample, Sink};
use crate::snapshot::{Reader, SnapshotError, Writer};
use crate::spec::{AnnealProtocol, Point, Span};
use crate::stats::autocorr;

/// Relaxation after e0 is made uniform, in time units.
const RELAX_TIME: f64 = 50.0;
/// Stress bins per map window, for locating the peak.
const BINS_PER_WINDOW: f64 = 10.0;
/// Half-width in strain of the local quadratic fits that smooth the stress bins before the peak
/// is read (3 bins of the default map window 0.1). On synthetic loadings (`analysis::peak`'s
/// tests) 3 bins either side cut the largest bin's bias of up to +0.11 to at most 0.04 and, on
/// broad peaks, its scatter by a third to three fifths; 5 bins bend a sharp peak (a fall of 0.8
/// over strain 0.05, as at B = 20) down by 0.04, 2 bins average too little noise.
const PEAK_HALF_WIDTH: f64 = 0.03;
/// Fraction of the loading, at its end, averaged for the plateau.
const PLATEAU_FRACTION: f64 = 0.3;

/// One explicit step of `e0 += rate lap(e0)` on the periodic lattice (`rate = D dt <= 1/5`, below the checkerboard limit 1/4).
fn diffuse(e0: &mut [f64], scratch: &mut [f64], l: usize, rate: f64) {
    scratch.copy_from_slice(e0);
    for i in 0..l {
        let (up, down) = ((i + l - 1) % l, (i + 1) % l);
        for j in 0..l {
            let (left, right) = ((j + l - 1) % l, (j + 1) % l);
            let c = scratch[i * l + j];
            let lap =
                scratch[up * l + j] + scratch[down * l + j] + scratch[i * l + left] + scratch[i * l + right] - 4.0 * c;
            e0[i * l + j] = c + rate * lap;
        }
    }
}

/// What an annealing step does after the lattice's step (taken with periodic basins): the
/// centres of both basin fields diffuse, `e0 += rate lap(e0)`, then every basin a strain has left
/// moves by whole periods to hold it again, keeping its half-width. Returns the periods crossed.
fn anneal_basins<R: Real>(m: &mut Lattice<R>, scratch: &mut [f64], rate: f64) -> u64 {
    if rate > 0.0 {
        let l = m.size();
        diffuse(&mut m.basins2.e0, scratch, l, rate);
        diffuse(&mut m.basins3.e0, scratch, l, rate);
    }
    m.wrap_basins()
}

/// Mean half-width of both basin fields.
fn mean_half_width<R: Real>(m: &Lattice<R>) -> f64 {
    let (d2, d3) = (m.basins2.d(), m.basins3.d());
    (d2.iter().sum::<f64>() + d3.iter().sum::<f64>()) / (d2.len() + d3.len()) as f64
}

/// The long-annealing limit: every basin centre and strain set to the sample's mean strain, so
/// that each site sits at the bottom of its basin with no internal stress. The half-widths,
/// whose distribution the steady state has shaped, are kept.
fn make_uniform<R: Real>(m: &mut Lattice<R>) {
    let n = m.e[0].len() as f64;
    let means: Vec<f64> = m.e.iter().map(|f| f.iter().sum::<f64>() / n).collect();
    m.e[0].fill(means[0]);
    for (c, basin) in [(1, &mut m.basins2), (2, &mut m.basins3)] {
        m.e[c].fill(means[c]);
        basin.e0.fill(means[c]);
    }
}

/// The stages of an annealed run.
const PREPARE: u32 = 0;
const ANNEAL: u32 = 1;
const RELAX: u32 = 2;
const LOAD: u32 = 3;

/// Where an annealed run is and what it keeps of its earlier stages, saved in its snapshots.
#[derive(Debug, Default)]
struct Kept {
    stage: u32,
    /// The preparation's averager as it ended (it is finished again on resume).
    flow: Vec<u8>,
    /// The runner's steps when the annealing and the relaxation began.
    anneal_start: u64,
    relax_start: u64,
    energy_before: f64,
    jumps_before: u64,
    half_width_before: f64,
    /// Energy when the diffusion ended (before the uniform limit, if any).
    energy_annealed: f64,
    energy_after: f64,
    anneal_jumps: u64,
    half_width_after: f64,
    /// The loading's e1 at its start, and e2 and the jump counts at its start and at every
    /// half map window.
    e1_start: Vec<f64>,
    e2_snaps: Vec<Vec<f64>>,
    act_snaps: Vec<Vec<u32>>,
}

impl Kept {
    fn save(&self) -> Vec<u8> {
        let mut w = Writer::new();
        w.u32(self.stage);
        w.bytes(&self.flow);
        for x in [self.anneal_start, self.relax_start, self.jumps_before, self.anneal_jumps] {
            w.u64(x);
        }
        for x in
            [self.energy_before, self.half_width_before, self.energy_annealed, self.energy_after, self.half_width_after]
        {
            w.f64(x);
        }
        w.f64s(&self.e1_start);
        w.u64(self.e2_snaps.len() as u64);
        for (e2, act) in self.e2_snaps.iter().zip(&self.act_snaps) {
            w.f64s(e2);
            w.u32s(act);
        }
        w.into_payload()
    }

    fn restore(bytes: &[u8]) -> Result<Self, SnapshotError> {
        let mut r = Reader::new(bytes);
        let stage = r.u32()?;
        let flow = r.bytes()?.to_vec();
        let (anneal_start, relax_start, jumps_before, anneal_jumps) = (r.u64()?, r.u64()?, r.u64()?, r.u64()?);
        let (energy_before, half_width_before, energy_annealed, energy_after, half_width_after) =
            (r.f64()?, r.f64()?, r.f64()?, r.f64()?, r.f64()?);
        let e1_start = r.f64s()?;
        let n = r.u64()?;
        let (mut e2_snaps, mut act_snaps) = (Vec::new(), Vec::new());
        for _ in 0..n {
            e2_snaps.push(r.f64s()?);
            act_snaps.push(r.u32s()?);
        }
        r.finish()?;
        Ok(Self {
            stage,
            flow,
            anneal_start,
            relax_start,
            energy_before,
            jumps_before,
            half_width_before,
            energy_annealed,
            energy_after,
            anneal_jumps,
            half_width_after,
            e1_start,
            e2_snaps,
            act_snaps,
        })
    }
}

/// The loading's stress bins (for the peak) and the plateau's samples.
#[derive(Debug)]
struct Loading {
    bin_steps: u64,
    plateau_start: u64,
    bins: Vec<f64>,
    bin: (f64, u64),
    plateau: Vec<f64>,
    /// Loading steps so far.
    step: u64,
}

impl<M> Sink<M> for Loading {
    fn push(&mut self, _r: usize, _m: &M, s: Sample) {
        self.bin.0 += s.stress;
        self.bin.1 += 1;
        if self.bin.1 == self.bin_steps {
            self.bins.push(self.bin.0 / self.bin.1 as f64);
            self.bin = (0.0, 0);
        }
        if self.step >= self.plateau_start {
            self.plateau.push(s.stress);
        }
        self.step += 1;
    }

    fn save(&self, w: &mut Writer) {
        w.f64s(&self.bins);
        w.f64(self.bin.0);
        w.u64(self.bin.1);
        w.f64s(&self.plateau);
        w.u64(self.step);
    }
}

impl Loading {
    fn restore(&mut self, r: &mut Reader<'_>) -> Result<(), SnapshotError> {
        self.bins = r.f64s()?;
        self.bin = (r.f64()?, r.u64()?);
        self.plateau = r.f64s()?;
        self.step = r.u64()?;
        Ok(())
    }
}

pub fn run<R: Real>(
    model: Lattice<R>,
    point: &Point,
    protocol: &AnnealProtocol,
    observer: &mut dyn Observer,
    resume: Resume<'_>,
) -> Result<SceneResult, RunError> {
    let (drive, dt) = (model.drive(), model.dt());
    let Drive::Strain { gd } = drive else { unreachable!("validated: annealed is strain-controlled") };
    let l = model.size();
    let prep = &protocol.prep;
    let n_prep = steps_for(prep.transient.unwrap_or(prep.first_run), drive, dt);
    let n_anneal = steps_for(Span::Time(protocol.anneal_time), drive, dt);
    let n_relax = if protocol.uniform { steps_for(Span::Time(RELAX_TIME), drive, dt) } else { 0 };
    let h = 0.5 * protocol.map_window;
    let n_snapshots = (protocol.load_strain / h).round().max(2.0) as u64;
    let n_per_snapshot = steps_for(Span::Strain(h), drive, dt).max(1);
    let n_load = n_snapshots * n_per_snapshot;
    let total = n_prep + n_anneal + n_relax + n_load;
    let mut runner = Runner::new(vec![model], observer, total, n_load, point.series_points);
    runner.recording = false;
    let mut flow = Averager::new(prep, drive, dt, 1);
    let bin_steps = steps_for(Span::Strain(protocol.map_window / BINS_PER_WINDOW), drive, dt).max(1);
    let plateau_start = ((1.0 - PLATEAU_FRACTION) * n_load as f64) as u64;
    let mut loading =
        Loading { bin_steps, plateau_start, bins: Vec::new(), bin: (0.0, 0), plateau: Vec::new(), step: 0 };
    let mut kept = Kept::default();
    runner.scene_state = kept.save();
    if let Some(mut r) = runner.resumable(resume)? {
        kept = Kept::restore(&runner.scene_state)?;
        match kept.stage {
            PREPARE => flow.restore_state(&mut r)?,
            LOAD => loading.restore(&mut r)?,
            _ => {}
        }
        r.finish()?;
        if kept.stage != PREPARE {
            let mut saved = Reader::new(&kept.flow);
            flow.restore_state(&mut saved)?;
            saved.finish()?;
        }
    }
    if kept.stage == PREPARE {
        match prep.transient {
            Some(_) => {
                let left = n_prep.saturating_sub(runner.steps());
                flow.run_fixed(&mut runner, "prepare", left)?;
            }
            None => flow.search(&mut runner, true, n_anneal + n_relax + n_load, "prepare")?,
        }
        let mut w = Writer::new();
        flow.save_state(&mut w);
        kept.flow = w.into_payload();
        kept.energy_before = runner.model().energy();
        kept.jumps_before = runner.model().jumps;
        kept.half_width_before = mean_half_width(runner.model());
        // "Stop driving": no applied stress, so the sample unloads while it anneals and the
        // loading starts from a stress-free state.
        runner.models[0].set_drive(Drive::Stress { sigma: 0.0 });
        kept.anneal_start = runner.steps();
        kept.stage = ANNEAL;
        runner.scene_state = kept.save();
    }
    let flow = flow.finish(l * l, true);
    runner.plan(kept.anneal_start + n_anneal + n_relax + n_load);

    // Annealing at zero stress: strains relax while the basin centres diffuse, on periodic
    // basins (the module's docs say why).
    if kept.stage == ANNEAL {
        let rate = protocol.diffusion * dt;
        let mut scratch = vec![0.0; l * l];
        runner.models[0].periodic_basins = true;
        for _ in runner.steps() - kept.anneal_start..n_anneal {
            runner.run("anneal", 1, |_, _, _| {})?;
            anneal_basins(&mut runner.models[0], &mut scratch, rate);
            // Here the state is whole: the step, its diffusion and the basins' moves are done.
            runner.checkpoint(&Nothing);
        }
        let m = &mut runner.models[0];
        m.periodic_basins = false;
        kept.energy_annealed = m.energy();
        if protocol.uniform {
            make_uniform(m);
        }
        kept.relax_start = runner.steps();
        kept.stage = RELAX;
        runner.scene_state = kept.save();
    }
    if kept.stage == RELAX {
        runner.run_into("relax", (kept.relax_start + n_relax).saturating_sub(runner.steps()), &mut Nothing)?;
        kept.energy_after = runner.model().energy();
        kept.anneal_jumps = runner.model().jumps - kept.jumps_before;
        kept.half_width_after = mean_half_width(runner.model());
        // Loading, with snapshots every half map window.
        runner.models[0].set_drive(drive);
        runner.recording = true;
        runner.strain_origin = runner.model().strain();
        kept.e1_start = runner.model().e[0].clone();
        kept.e2_snaps = vec![runner.model().e[1].clone()];
        kept.act_snaps = vec![runner.model().activity.clone()];
        kept.stage = LOAD;
        runner.scene_state = kept.save();
    }
    for k in kept.e2_snaps.len() as u64 - 1..n_snapshots {
        runner.run_into("load", ((k + 1) * n_per_snapshot).saturating_sub(loading.step), &mut loading)?;
        kept.e2_snaps.push(runner.model().e[1].clone());
        kept.act_snaps.push(runner.model().activity.clone());
        runner.scene_state = kept.save();
    }
    let Loading { bins, plateau, .. } = loading;
    runner.hand_over_final_state(Lattice::final_arrays);
    runner.flush_row();

    let bin_width = protocol.map_window / BINS_PER_WINDOW;
    let fit_bins = ((PEAK_HALF_WIDTH / bin_width).round() as usize).max(1);
    let peak = peak::smoothed_peak(&bins, fit_bins);
    let (peak_bin, sigma_peak) = (peak.bin, peak.value);
    let strain_peak = (peak_bin as f64 + 0.5) * bin_width;
    let plateau = autocorr::analyse(&plateau);
    let plateau_mean = plateau.map_or(f64::NAN, |p| p.mean);
    let sigma_flow = &flow.measured;
    let overshoot_err = peak.error.hypot(sigma_flow.error.unwrap_or(0.0));
    let k_peak = ((strain_peak / h).round() as usize).min(kept.e2_snaps.len() - 1);
    let last = kept.e2_snaps.len() - 1;
    let window =
        |a: usize, b: usize| scaled_difference(&kept.e2_snaps[b], &kept.e2_snaps[a], 1.0 / ((b - a) as f64 * h));
    let (a0, b1) = (k_peak.saturating_sub(2), (k_peak + 2).min(last));
    let mut maps = vec![
        FieldMap { name: "window_a".into(), l, values: window(a0, k_peak.max(a0 + 1)) },
        FieldMap { name: "window_b".into(), l, values: window(b1.saturating_sub(2).min(k_peak), b1) },
        FieldMap { name: "window_c".into(), l, values: window(last - 2, last) },
    ];
    let e1_end = runner.model().e[0].clone();
    maps.push(FieldMap { name: "e1_change".into(), l, values: scaled_difference(&e1_end, &kept.e1_start, 1.0) });
    maps.push(FieldMap { name: "e1".into(), l, values: e1_end });

    // Band width against strain since the peak, from the plastic activity since then.
    let widths: Vec<[f64; 2]> = (k_peak + 1..=last)
        .map(|k| {
            [(k - k_peak) as f64 * h, band::band_width(&activity_since(&kept.act_snaps[k], &kept.act_snaps[k_peak]), l)]
        })
        .collect();
    let exponent = fit::power_law(&widths);
    // And from the strain accumulated since then, across the band: the strip that carries it,
    // along the diagonal the last window's band follows.
    let since_peak = |k: usize| scaled_difference(&kept.e2_snaps[k], &kept.e2_snaps[k_peak], 1.0);
    let diagonal = band::band_diagonal(&since_peak(last), l);
    let strips: Vec<[f64; 2]> = (k_peak + 1..=last)
        .map(|k| [(k - k_peak) as f64 * h, band::strip_width(&since_peak(k), l, diagonal)])
        .collect();
    let strip_exponent = fit::power_law(&strips);

    let sites = l * l;
    let renamed = |s: &Scalar, name: &str| Scalar { name: name.into(), ..s.clone() };
    let mut scalars = vec![renamed(sigma_flow, "sigma_flow")];
    scalars.extend(flow.scalars.iter().find(|s| s.name == "e1").map(|s| renamed(s, "e1_flow")));
    scalars.extend([
        Scalar::new("sigma_peak", sigma_peak, Some(peak.error)),
        Scalar::new("peak_fit_half_width", fit_bins as f64 * bin_width, None),
        Scalar::new("strain_peak", strain_peak, None),
        Scalar::new("sigma_plateau", plateau_mean, plateau.map(|p| p.error)),
        Scalar::new("overshoot", sigma_peak - sigma_flow.value, Some(overshoot_err)),
        Scalar::new("energy_before_anneal", kept.energy_before, None),
        Scalar::new("energy_annealed", kept.energy_annealed, None),
        Scalar::new("energy_after_anneal", kept.energy_after, None),
        Scalar::new("anneal_jumps_per_site", kept.anneal_jumps as f64 / sites as f64, None),
        Scalar::new("half_width_prepared", kept.half_width_before, None),
        Scalar::new("half_width_loaded", kept.half_width_after, None),
        Scalar::new("gd", gd, None),
    ]);
    if let Some(w) = widths.last() {
        scalars.push(Scalar::new("band_width_final", w[1], None));
    }
    let mut warnings: Vec<String> = flow.warnings.iter().map(|w| format!("preparation: {w}")).collect();
    match exponent {
        Some(fit) => scalars.push(Scalar::new("band_exponent", fit.slope, Some(fit.slope_err))),
        None => warnings.push("too few windows after the peak to fit the band-width exponent".into()),
    }
    if let Some(w) = strips.last() {
        scalars.push(Scalar::new("band_strip_width_final", w[1], None));
    }
    if let Some(fit) = strip_exponent {
        scalars.push(Scalar::new("band_strip_exponent", fit.slope, Some(fit.slope_err)));
    }
    if peak_bin + 1 >= bins.len() {
        warnings.push("the stress peaks at the end of the loading: lengthen load_strain".into());
    }
    Ok(SceneResult {
        scalars,
        convergence: Some(flow.convergence),
        warnings,
        steps: runner.steps(),
        series: std::mem::take(&mut runner.rows),
        maps,
        curves: vec![
            Curve { name: "band_width".into(), x: "strain_since_peak".into(), y: "width".into(), points: widths },
            Curve { name: "band_strip_width".into(), x: "strain_since_peak".into(), y: "width".into(), points: strips },
        ],
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn diffusion_conserves_the_mean_and_smooths() {
        let l = 8;
        let mut e0: Vec<f64> = (0..l * l).map(|i| ((i * 13) % 7) as f64).collect();
        let mean = e0.iter().sum::<f64>() / 64.0;
        let spread = |v: &[f64]| v.iter().map(|x| (x - mean).powi(2)).sum::<f64>();
        let before = spread(&e0);
        let mut scratch = vec![0.0; l * l];
        for _ in 0..50 {
            diffuse(&mut e0, &mut scratch, l, 0.2);
        }
        assert!((e0.iter().sum::<f64>() / 64.0 - mean).abs() < 1e-12);
        assert!(spread(&e0) < 1e-3 * before);
    }

    #[test]
    fn annealing_never_raises_the_energy() {
        use crate::integrator::Integrator;
        use crate::lattice::LatticeParams;
        use crate::params::{Material, SystemSize};
        // The scene's annealing on a flowing L = 16 sample: zero stress, periodic basins, centres
        // diffusing at the default rate 0.2. (At 1 the energy rises in the first step, while the
        // sample still carries its flow stress: 0.933 -> 0.954 at alpha = 0.4.)
        for alpha in [0.0, 0.4] {
            let diffusion = 0.2;
            let material = Material::new(alpha, 4.0, 0.0).unwrap();
            let drive = Drive::strain(0.01).unwrap();
            let p = LatticeParams::new(SystemSize::new(16).unwrap(), material, drive, 0.01, Integrator::Euler).unwrap();
            let mut m: Lattice = Lattice::new(p, 3);
            while m.strain() < 3.0 {
                m.step().unwrap();
            }
            let (d, jumps) = (m.basins2.d().to_vec(), m.jumps);
            m.set_drive(Drive::Stress { sigma: 0.0 });
            m.periodic_basins = true;
            let mut scratch = vec![0.0; 256];
            let (first, mut last, mut largest_rise) = (m.energy(), m.energy(), f64::NEG_INFINITY);
            let mut periods = 0;
            for step in 0..5000 {
                m.step().unwrap();
                periods += anneal_basins(&mut m, &mut scratch, diffusion * 0.01);
                let e = m.energy();
                largest_rise = largest_rise.max(e - last);
                assert!(e <= last + 1e-12 * last.abs(), "alpha = {alpha}: energy rose at step {step}: {last} -> {e}");
                last = e;
            }
            assert_eq!(m.basins2.d(), &d[..], "the half-widths were redrawn");
            assert_eq!(m.jumps, jumps + periods, "only the basins' moves count jumps");
            eprintln!(
                "measured: alpha = {alpha}: energy {first:.4} -> {last:.4} in 50 time units, largest step change {largest_rise:.2e}, {:.3} periods crossed per site",
                periods as f64 / 256.0
            );
        }
    }
}
