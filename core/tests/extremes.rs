//! The extremes of every parameter (alpha, B, gd, p, L, dt): each point either runs to finite
//! results or is refused up front with a message naming the field. Runs are short; what is
//! checked is that nothing non-finite or unbounded comes out.

use yieldsweep_core::observe::Silent;
use yieldsweep_core::params::lattice_dt_bound;
use yieldsweep_core::run::{run_point, RunError};
use yieldsweep_core::spec::{ModelKind, PointSpec, Precision};

fn lattice(l: i64) -> PointSpec {
    PointSpec {
        model: Some(ModelKind::Lattice),
        l: Some(l),
        transient_strain: Some(0.0),
        window_strain: Some(0.05),
        series_points: Some(10),
        ..Default::default()
    }
}

fn one_site() -> PointSpec {
    PointSpec {
        model: Some(ModelKind::OneSite),
        transient_strain: Some(0.0),
        window_strain: Some(5.0),
        series_points: Some(10),
        ..Default::default()
    }
}

fn finite_or_refused(spec: &PointSpec, what: &str) {
    match run_point(spec, &mut Silent) {
        Ok(o) => assert!(o.all_finite(), "{what}: non-finite result {o:?}"),
        Err(RunError::Invalid(e)) => {
            assert!(
                !e.field.is_empty() && e.reason.contains("must") || e.reason.contains("not a parameter"),
                "{what}: unclear refusal {e}"
            )
        }
        Err(e) => panic!("{what}: {e}"),
    }
}

#[test]
fn every_corner_of_alpha_b_gd_p_runs_finite() {
    for &alpha in &[-1.0, 1.0] {
        for &b in &[0.05, 50.0] {
            for &gd in &[1e-4f64, 10.0] {
                for &p in &[-2.0, 5.0] {
                    let what = format!("alpha {alpha} B {b} gd {gd} p {p}");
                    let window = (gd * 200.0).min(1.0);
                    for precision in [Precision::F64, Precision::F32] {
                        let mut s = lattice(8);
                        (s.alpha, s.b, s.gd, s.p, s.window_strain, s.precision) =
                            (Some(alpha), Some(b), Some(gd), Some(p), Some(window), Some(precision));
                        finite_or_refused(&s, &format!("lattice {precision:?} {what}"));
                    }
                    let mut s = one_site();
                    (s.alpha, s.b, s.gd, s.p, s.window_strain) =
                        (Some(alpha), Some(b), Some(gd), Some(p), Some(window));
                    finite_or_refused(&s, &format!("one-site {what}"));
                }
            }
        }
    }
}

#[test]
fn smallest_and_large_lattices_run() {
    for precision in [Precision::F64, Precision::F32] {
        let mut s = lattice(4);
        (s.window_strain, s.precision) = (Some(1.0), Some(precision));
        assert!(run_point(&s, &mut Silent).unwrap().all_finite(), "L = 4, {precision:?}");
        let mut s = lattice(1024);
        (s.window_strain, s.precision) = (Some(0.002), Some(precision));
        assert!(run_point(&s, &mut Silent).unwrap().all_finite(), "L = 1024, {precision:?}");
    }
}

#[test]
fn dt_at_the_bound_runs_and_above_it_is_refused() {
    for &(alpha, b) in &[(0.0, 4.0), (1.0, 50.0), (-1.0, 0.05)] {
        let bound = lattice_dt_bound(b, alpha);
        let mut s = lattice(16);
        (s.alpha, s.b, s.dt, s.window_strain) = (Some(alpha), Some(b), Some(bound), Some(0.3));
        assert!(run_point(&s, &mut Silent).unwrap().all_finite(), "dt at the bound {bound}");
        s.dt = Some(bound * 1.01);
        match run_point(&s, &mut Silent) {
            Err(RunError::Invalid(e)) => assert!(e.field == "dt" && e.reason.contains("stability bound"), "{e}"),
            other => panic!("dt above the bound ran: {other:?}"),
        }
    }
}

#[test]
fn out_of_range_values_are_refused_by_name() {
    type Mutation = Box<dyn Fn(&mut PointSpec)>;
    let cases: Vec<(&str, Mutation)> = vec![
        ("alpha", Box::new(|s| s.alpha = Some(2.5))),
        ("alpha", Box::new(|s| s.alpha = Some(f64::NAN))),
        ("B", Box::new(|s| s.b = Some(0.0))),
        ("B", Box::new(|s| s.b = Some(f64::INFINITY))),
        ("p", Box::new(|s| s.p = Some(-11.0))),
        ("gd", Box::new(|s| s.gd = Some(-1.0))),
        ("gd", Box::new(|s| s.gd = Some(0.0))),
        ("L", Box::new(|s| s.l = Some(6000))),
        ("L", Box::new(|s| s.l = Some(7))),
        ("dt", Box::new(|s| s.dt = Some(0.0))),
        ("window_strain", Box::new(|s| s.window_strain = Some(0.0))),
        (
            "window_strain",
            Box::new(|s| {
                s.gd = Some(1e-4);
                s.l = Some(1024);
                s.window_strain = Some(10.0)
            }),
        ),
    ];
    for (field, mutate) in cases {
        let mut s = lattice(8);
        mutate(&mut s);
        match s.normalized().and_then(|n| n.validate()) {
            Err(e) => assert_eq!(e.field, field, "{e}"),
            Ok(_) => panic!("{field}: accepted {s:?}"),
        }
    }
}
