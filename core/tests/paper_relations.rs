//! The paper's relations that a short run can show (MODEL.md §3), each through the public API
//! exactly as a sweep point would run it, and judged by the same functions as `docs/PAPER.md`
//! (`analysis::relations`), with a margin of errors where a sweep's verdict has none.

use yieldsweep_core::analysis::relations::{self as rel, Measured, NonUniformity, Series, Verdict};
use yieldsweep_core::observe::Silent;
use yieldsweep_core::outcome::Outcome;
use yieldsweep_core::run::run_point;
use yieldsweep_core::spec::{Critical, PointSpec, SceneKind};

fn run(spec: PointSpec) -> Outcome {
    run_point(&spec, &mut Silent).expect("point runs")
}

fn scalar(o: &Outcome, name: &str) -> (f64, f64) {
    let s = o.scalar(name).unwrap_or_else(|| panic!("no scalar {name}"));
    (s.value, s.error.unwrap_or(0.0))
}

fn at(at: f64, (value, error): (f64, f64)) -> Measured {
    Measured { at, value, error }
}

fn assert_held(v: Verdict) {
    assert!(v.held, "did not hold: {}. Measured: {}", v.relation, v.measured);
}

/// A short search for the steady state (two replicas, strain 20, at most 40): these relations
/// show well before the slow ageing matters.
fn short(spec: PointSpec) -> PointSpec {
    PointSpec { replicas: spec.replicas.or(Some(2)), min_strain: Some(20.0), max_strain: Some(40.0), ..spec }
}

fn slip(alpha: f64) -> Measured {
    let o = run(short(PointSpec {
        scene: Some(SceneKind::SlipOrientation),
        alpha: Some(alpha),
        l: Some(64),
        series_points: Some(0),
        ..Default::default()
    }));
    assert!(o.all_finite());
    at(alpha, scalar(&o, "delta"))
}

#[test]
fn slip_lines_at_45_degrees_without_coupling() {
    assert_held(rel::slip_at_45_without_coupling(&[slip(0.0)]));
}

#[test]
fn slip_deviation_is_antisymmetric_in_alpha() {
    let (plus, minus) = (slip(0.3), slip(-0.3));
    assert_held(rel::slip_antisymmetric(&[minus, plus], 2.0));
    // Antisymmetric: the two magnitudes agree within their errors (3 sigma).
    let (p, m) = (plus.value, minus.value);
    assert!((p + m).abs() < 3.0 * plus.error.hypot(minus.error) + 0.5, "{p} vs {m}");
}

#[test]
fn volume_grows_with_rate_and_with_alpha() {
    let e1 = |alpha: f64, gd: f64| {
        let o = run(PointSpec {
            scene: Some(SceneKind::FlowCurve),
            alpha: Some(alpha),
            gd: Some(gd),
            l: Some(32),
            transient_strain: Some(0.5),
            window_strain: Some(1.0),
            series_points: Some(0),
            ..Default::default()
        });
        scalar(&o, "e1")
    };
    let (alphas, rates) = ([0.2, 0.4], [0.03, 0.3]);
    let grid: Vec<Vec<(f64, f64)>> = alphas.iter().map(|&a| rates.iter().map(|&g| e1(a, g)).collect()).collect();
    let by_alpha: Vec<Series> =
        (0..2).map(|i| Series { at: alphas[i], points: (0..2).map(|j| at(rates[j], grid[i][j])).collect() }).collect();
    let by_gd: Vec<Series> =
        (0..2).map(|j| Series { at: rates[j], points: (0..2).map(|i| at(alphas[i], grid[i][j])).collect() }).collect();
    // Three combined errors: at least the 2 (e_a + e_b) this test asked before the relations.
    assert_held(rel::e1_rises_with_rate(&by_alpha, 3.0));
    assert_held(rel::e1_rises_with_alpha(&by_gd, 3.0));
}

#[test]
fn envelope_slope_grows_with_alpha() {
    // Same seed at both pressures: the basins start identical, so the noise partly cancels in
    // the difference.
    let delta_sigma = |alpha: f64| {
        let sigma = |p: f64| {
            let o = run(PointSpec {
                scene: Some(SceneKind::FailureEnvelope),
                alpha: Some(alpha),
                p: Some(p),
                l: Some(16),
                gd: Some(0.005),
                transient_strain: Some(1.0),
                window_strain: Some(1.0),
                series_points: Some(0),
                ..Default::default()
            });
            scalar(&o, "sigma")
        };
        let (s0, e0) = sigma(0.0);
        let (s1, e1) = sigma(1.0);
        at(alpha, (s1 - s0, e0.hypot(e1)))
    };
    let slopes = [delta_sigma(0.1), delta_sigma(0.5)];
    assert_held(rel::friction_grows_with_alpha("phi", &slopes, 2.0));
    assert!(slopes.iter().all(|s| s.value > 0.0), "{slopes:?}");
}

#[test]
fn local_friction_angle_is_close_to_the_envelope_angle() {
    // One element at the lattice's B = 4, by quasi-static yielding: sin(phi0) ~ alpha <pi/D> / B
    // = 1.09 alpha, the paper's phi0 ~ 1.1 alpha ~ phi.
    let sigma = |alpha: f64, p: f64| {
        let o = run(PointSpec {
            scene: Some(SceneKind::LocalFriction),
            alpha: Some(alpha),
            p: Some(p),
            ..Default::default()
        });
        scalar(&o, "sigma").0
    };
    for alpha in [0.1, 0.2, 0.4] {
        let sin_phi0 = sigma(alpha, 0.5) - sigma(alpha, -0.5);
        assert_held(rel::friction_near_paper("phi0", sin_phi0.asin() / alpha, None, 0.1));
    }
    // The flow protocol (spring k = 0.1, slow rate) gives a larger slope: its time average
    // weights the strongest basins (docs/paper-notes.md).
    let flow = |p: f64| {
        let o = run(PointSpec {
            scene: Some(SceneKind::LocalFriction),
            critical: Some(Critical::Flow),
            alpha: Some(0.4),
            p: Some(p),
            window_strain: Some(600.0),
            series_points: Some(0),
            ..Default::default()
        });
        scalar(&o, "sigma").0
    };
    let slope = flow(1.0) - flow(0.0);
    assert!(slope > 0.2 && slope < 0.8, "sin phi0 = {slope} at alpha = 0.4 (flow)");
}

#[test]
fn annealed_scene_reports_peak_windows_and_band() {
    let o = run(PointSpec {
        scene: Some(SceneKind::Annealed),
        l: Some(16),
        alpha: Some(0.4),
        gd: Some(0.01),
        prep_strain: Some(0.3),
        anneal_time: Some(5.0),
        load_strain: Some(0.6),
        ..Default::default()
    });
    assert!(o.all_finite());
    for name in ["window_a", "window_b", "window_c", "e1", "e1_change"] {
        assert!(o.map(name).is_some(), "missing map {name}");
    }
    // The overshoot carries the noise of the smoothed peak as its error.
    let (overshoot, err) = scalar(&o, "overshoot");
    assert!(overshoot.is_finite() && err > 0.0, "overshoot {overshoot} ± {err}");
    for curve in ["band_width", "band_strip_width"] {
        assert!(o.curves.iter().any(|c| c.name == curve && !c.points.is_empty()), "no curve {curve}");
    }
    for name in ["band_exponent", "band_strip_exponent", "band_width_final", "band_strip_width_final"] {
        assert!(o.scalar(name).is_some(), "no scalar {name}");
    }
    assert!(o.series.first().unwrap().strain < 0.1, "series starts at the loading");
}

#[test]
fn annealing_lowers_the_energy_at_every_stage() {
    // What a user sees of the annealing's energy: the flowing sample's, the energy when the
    // diffusion stops, and after the uniform limit's relaxation (each step's energy is checked in
    // `scenes::annealed`'s unit test `annealing_never_raises_the_energy`).
    for alpha in [0.0, 0.4] {
        let o = run(PointSpec {
            scene: Some(SceneKind::Annealed),
            l: Some(16),
            alpha: Some(alpha),
            gd: Some(0.01),
            prep_strain: Some(3.0),
            anneal_time: Some(20.0),
            load_strain: Some(0.5),
            series_points: Some(0),
            ..Default::default()
        });
        let energy = |name| scalar(&o, name).0;
        let stages = [energy("energy_before_anneal"), energy("energy_annealed"), energy("energy_after_anneal")];
        eprintln!("measured: alpha = {alpha}: energy flowing, annealed, relaxed {stages:?}");
        assert!(stages.iter().all(|e| e.is_finite() && *e >= 0.0), "{stages:?}");
        assert!(stages[1] < stages[0] && stages[2] <= stages[1], "alpha = {alpha}: energy rose: {stages:?}");
    }
}

/// An annealed point at alpha = 0, B = 4, L = `l`, gd = 0.01 from a steady state of strain 15
/// (long enough for the half-widths to be selected), loaded for strain 1.
fn annealed(l: i64, anneal_time: f64, uniform: bool) -> Outcome {
    run(PointSpec {
        scene: Some(SceneKind::Annealed),
        l: Some(l),
        alpha: Some(0.0),
        gd: Some(0.01),
        prep_strain: Some(15.0),
        anneal_time: Some(anneal_time),
        anneal_uniform: Some(uniform),
        load_strain: Some(1.0),
        series_points: Some(0),
        ..Default::default()
    })
}

#[test]
fn annealed_sample_overshoots_at_alpha_zero() {
    // The paper: "even in this case [alpha = 0] an overshoot is observed". The default anneal
    // (time 100, D = 0.2, then the uniform limit) keeps the half-widths the steady state selected.
    let o = annealed(32, 100.0, true);
    let overshoot = scalar(&o, "overshoot");
    eprintln!("measured: L = 32, alpha = 0: overshoot {:.3} ± {:.3}", overshoot.0, overshoot.1);
    assert_held(rel::overshoot_in_every_sample(&[at(0.0, overshoot)]));
    assert_eq!(scalar(&o, "half_width_loaded"), scalar(&o, "half_width_prepared"), "the anneal redrew half-widths");
}

#[test]
fn a_longer_finite_anneal_comes_closer_to_the_uniform_limit() {
    // Without the limit, the energy left when the diffusion stops falls with the anneal's time
    // towards the limit's (every site at the bottom of its basin), and the half-widths stay those
    // the steady state selected, as the limit keeps them.
    let energies: Vec<f64> = [5.0, 50.0, 500.0]
        .iter()
        .map(|&t| {
            let o = annealed(16, t, false);
            assert_eq!(scalar(&o, "half_width_loaded"), scalar(&o, "half_width_prepared"));
            scalar(&o, "energy_annealed").0
        })
        .collect();
    let limit = scalar(&annealed(16, 5.0, true), "energy_after_anneal").0;
    eprintln!("measured: energy after annealing 5, 50, 500: {energies:?}; the uniform limit {limit:e}");
    assert!(energies.windows(2).all(|w| w[1] < w[0]), "energy after annealing does not fall: {energies:?}");
    assert!(energies[2] - limit < 0.2 * (energies[1] - limit), "the long anneal is not closer: {energies:?}");
}

#[test]
fn annealed_sample_overshoots_its_plateau_when_volume_is_stiff() {
    // The uniform-e0 sample yields when its weakest basins (half-width 1, largest force pi) give
    // way, near sigma = pi whatever B is; the steady flow stress falls with B (3.6 at B = 4,
    // 2.5-2.7 at B = 20). So the overshoot stands far clear at B = 20 even from a preparation of
    // strain 1, too short to select the half-widths (docs/PAPER.md).
    let o = run(PointSpec {
        scene: Some(SceneKind::Annealed),
        l: Some(32),
        alpha: Some(0.0),
        b: Some(20.0),
        gd: Some(0.01),
        prep_strain: Some(1.0),
        anneal_time: Some(0.0),
        load_strain: Some(1.0),
        seed: Some(2),
        series_points: Some(0),
        ..Default::default()
    });
    let (peak, _) = scalar(&o, "sigma_peak");
    let overshoot = at(0.0, scalar(&o, "overshoot"));
    let (strain_peak, _) = scalar(&o, "strain_peak");
    assert_held(rel::overshoot_in_every_sample(&[overshoot]));
    assert!(strain_peak < 0.5, "the peak comes early, at {strain_peak}");
    assert!((0.8 * std::f64::consts::PI..1.3 * std::f64::consts::PI).contains(&peak), "peak {peak} is not near pi");
}

#[test]
fn non_uniform_yielding_reports_its_numbers() {
    let o = run(PointSpec {
        scene: Some(SceneKind::NonUniformYielding),
        alpha: Some(0.4),
        l: Some(32),
        transient_strain: Some(0.5),
        window_strain: Some(1.0),
        series_points: Some(0),
        ..Default::default()
    });
    let (frozen, _) = scalar(&o, "frozen_fraction");
    assert!((0.0..=1.0).contains(&frozen));
    assert!(o.map("accumulated_e2").is_some() && o.map("e1").is_some() && o.map("activity").is_some());
    assert!(o.scalar("strain_e1_correlation").is_some());
}

#[test]
fn coupling_makes_the_strain_spread_persist() {
    // CV(w) ~ w^-nu of the accumulated strain over nested windows: uniform flow averages out
    // (nu towards 1/2), localised flow keeps its spread (nu towards 0). Coupling lowers nu.
    let nu = |alpha: f64| {
        let o = run(short(PointSpec {
            scene: Some(SceneKind::NonUniformYielding),
            alpha: Some(alpha),
            l: Some(32),
            window_strain: Some(8.0),
            replicas: Some(1),
            series_points: Some(0),
            ..Default::default()
        }));
        assert!(o.curves.iter().any(|c| c.name == "strain_cv_by_window" && c.points.len() == 5));
        at(alpha, scalar(&o, "strain_cv_exponent"))
    };
    let m = NonUniformity { nu: vec![nu(0.0), nu(0.4)], ..Default::default() };
    assert!(m.nu[0].value > 0.3, "nu = {:?} at alpha = 0", m.nu[0]);
    assert_held(rel::non_uniformity_grows_with_alpha(&m, 5.0));
}
