//! How a lattice run reaches its steady state, through the public API as a sweep point runs:
//! the transient detected and recorded, a budget too small said so, targets that extend the run,
//! and a fixed protocol whose window starts in the transient diagnosed.

use yieldsweep_core::observe::Silent;
use yieldsweep_core::outcome::{Convergence, Outcome};
use yieldsweep_core::run::run_point;
use yieldsweep_core::spec::{ModelKind, PointSpec, SceneKind, TargetValue};

fn small(alpha: f64, gd: f64) -> PointSpec {
    PointSpec {
        scene: Some(SceneKind::FlowCurve),
        l: Some(16),
        alpha: Some(alpha),
        gd: Some(gd),
        replicas: Some(2),
        series_points: Some(0),
        ..Default::default()
    }
}

fn run(spec: PointSpec) -> (Outcome, Convergence) {
    let o = run_point(&spec, &mut Silent).expect("point runs");
    assert!(o.all_finite());
    let c = o.convergence.clone().expect("a lattice run says how it converged");
    (o, c)
}

#[test]
fn the_steady_state_is_detected_and_recorded() {
    let (o, c) = run(PointSpec { min_strain: Some(10.0), ..small(0.0, 0.3) });
    eprintln!(
        "measured: L = 16, alpha = 0, gd = 0.3: steady from strain {} of {} ({})",
        c.equilibration, c.run, c.stopped
    );
    assert!(c.converged && c.stopped == "steady", "{c:?} {:?}", o.warnings);
    assert!(c.equilibration > 0.0 && 2.0 * c.equilibration <= c.run + 1e-9, "{c:?}");
    // Every point that stops at this strain averages over the same window, whatever its start.
    assert!((c.window[0] - c.run / 2.0).abs() < 1e-3 * c.run, "the average is the run's second half: {c:?}");
    assert_eq!(c.target_met, Some(true));
    // The chance another seed stops at another doubling is a probability (in the errors).
    assert!((0.0..1.0).contains(&c.stop_chance), "{c:?}");
    // The run is the first run doubled: 10, 20, 40, ...
    let doublings = (c.run / 10.0).log2();
    assert!((doublings - doublings.round()).abs() < 1e-3, "run {}", c.run);
    let sigma = o.scalar("sigma").unwrap();
    assert!(sigma.tau.unwrap() > 0.0 && sigma.n_eff.unwrap() > 10.0, "{sigma:?}");
    assert!(o.warnings.is_empty(), "{:?}", o.warnings);
    // The drift across the averaged part, and what it predicts a run twice as long would change
    // (a second-half window moves 2.04 times its drift if the mean ages as ln strain).
    let drift = o.scalar("sigma_drift").unwrap().value;
    let systematic = sigma.systematic.unwrap();
    assert!((systematic - 2.0403 * drift.abs()).abs() <= 1e-3 * systematic + 1e-15, "{sigma:?} drift {drift}");
    assert_eq!(sigma.total_error(), Some(sigma.error.unwrap().hypot(systematic)));
}

#[test]
fn a_run_that_cannot_equilibrate_within_its_budget_says_so() {
    // Strain 1 is the elastic loading and the first yielding: no steady state yet.
    let (o, c) = run(PointSpec { min_strain: Some(0.5), max_strain: Some(1.0), ..small(0.4, 0.1) });
    assert!(!c.converged && c.stopped == "budget" && c.run == 1.0, "{c:?}");
    // It could not have run longer: no other stop to mix with.
    assert_eq!(c.stop_chance, 0.0);
    assert!(
        o.warnings.iter().any(|w| w.starts_with("not converged") && w.contains("max_strain = 1")),
        "{:?}",
        o.warnings
    );
}

#[test]
fn a_tighter_target_runs_longer_and_says_when_it_is_not_met() {
    let loose = run(PointSpec { min_strain: Some(10.0), ..small(0.0, 0.3) }).1;
    let target = Some([("sigma".to_string(), TargetValue::Text("0.05%".into()))].into());
    let (o, tight) = run(PointSpec { min_strain: Some(10.0), max_strain: Some(40.0), target, ..small(0.0, 0.3) });
    // (A span rounds to whole steps: 40 / (0.3 x 0.01) is 13333 steps, strain 39.999.)
    assert!(tight.run >= loose.run.min(40.0) - 0.01, "{tight:?} vs {loose:?}");
    assert_eq!((tight.target_met, tight.stopped.as_str()), (Some(false), "budget"), "{tight:?}");
    assert!(o.warnings.iter().any(|w| w.starts_with("target error of sigma not met")), "{:?}", o.warnings);
}

#[test]
fn a_fixed_window_in_the_transient_is_diagnosed() {
    let spec = PointSpec { transient_strain: Some(0.3), window_strain: Some(3.0), ..small(0.4, 0.1) };
    let (o, c) = run(spec);
    assert_eq!((c.stopped.as_str(), c.stop_chance), ("fixed", 0.0));
    assert!((c.window[0] - 0.3).abs() < 1e-9, "the window starts where it was told to: {c:?}");
    assert!(!c.converged, "{c:?}");
    assert!(o.warnings.iter().any(|w| w.starts_with("not converged")), "{:?}", o.warnings);
}

#[test]
fn every_lattice_scene_measures_after_its_steady_state() {
    let short = |scene| PointSpec {
        scene: Some(scene),
        min_strain: Some(4.0),
        max_strain: Some(8.0),
        replicas: if scene == SceneKind::SlipOrientation { Some(2) } else { None },
        window_strain: if scene == SceneKind::NonUniformYielding { Some(1.0) } else { None },
        ..small(0.2, 0.1)
    };
    for scene in [SceneKind::SlipOrientation, SceneKind::NonUniformYielding] {
        let (o, c) = run(short(scene));
        // The measurement windows follow the search: they start where it ended.
        assert!(c.window[0] >= 4.0 - 1e-9 && c.window[0] >= c.equilibration, "{scene:?}: {c:?}");
        assert!(o.maps.iter().any(|m| m.name == "accumulated_e2"), "{scene:?}");
    }
    let annealed = PointSpec {
        scene: Some(SceneKind::Annealed),
        gd: Some(0.05),
        anneal_time: Some(5.0),
        load_strain: Some(0.6),
        ..short(SceneKind::Annealed)
    };
    let (o, c) = run(PointSpec { replicas: None, ..annealed });
    // Its convergence is the preparation's, and the overshoot is judged against that flow stress.
    assert!(c.run >= 4.0 - 1e-9 && c.replicas == 1, "{c:?}");
    let flow = o.scalar("sigma_flow").expect("the prepared flow stress").value;
    let (peak, overshoot) = (o.scalar("sigma_peak").unwrap().value, o.scalar("overshoot").unwrap().value);
    assert!((overshoot - (peak - flow)).abs() < 1e-12, "overshoot {overshoot}, peak {peak}, flow {flow}");
}

#[test]
fn only_a_lattice_states_a_systematic_error() {
    // One site renews itself at every jump: its drift is noise, not ageing, and is only reported.
    let spec = PointSpec {
        model: Some(ModelKind::OneSite),
        scene: Some(SceneKind::SteadyState),
        l: None,
        replicas: None,
        ..small(0.2, 0.3)
    };
    let o = run_point(&spec, &mut Silent).expect("point runs");
    let sigma = o.scalar("sigma").unwrap();
    assert!(sigma.error.is_some() && sigma.systematic.is_none(), "{sigma:?}");
    assert!(o.scalar("sigma_drift").is_some());
}
