//! An outcome's site-steps (what its run took, sent with its provenance) are counted in the
//! unit a point's cost is planned in: for fixed spans the two agree.

use yieldsweep_core::integrator::Integrator;
use yieldsweep_core::observe::Silent;
use yieldsweep_core::run::run_point;
use yieldsweep_core::spec::{ModelKind, PointSpec};

#[test]
fn a_run_takes_the_site_steps_its_plan_said() {
    let lattice = PointSpec {
        model: Some(ModelKind::Lattice),
        l: Some(8),
        replicas: Some(2),
        integrator: Some(Integrator::Heun),
        transient_strain: Some(0.1),
        window_strain: Some(0.2),
        series_points: Some(0),
        ..Default::default()
    };
    let one_site = PointSpec {
        model: Some(ModelKind::OneSite),
        transient_strain: Some(1.0),
        window_strain: Some(3.0),
        series_points: Some(0),
        ..Default::default()
    };
    for (spec, sites_x_stages_x_replicas) in [(lattice, 64 * 2 * 2), (one_site, 1)] {
        let planned = spec.normalized().and_then(|n| n.validate()).expect("a valid point").site_steps();
        let outcome = run_point(&spec, &mut Silent).expect("the point runs");
        assert_eq!(outcome.site_steps(), outcome.steps * sites_x_stages_x_replicas);
        let ran = outcome.site_steps() as f64;
        assert!((ran - planned).abs() <= 1e-3 * planned, "ran {ran} site-steps, planned {planned}");
    }
}
