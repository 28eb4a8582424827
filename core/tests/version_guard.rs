//! The guard of the result cache: a point's key is its normalized spec and `SOLVER_VERSION`, so
//! a change that alters a number without a bump would have the server reuse stale results.
//! Fixed check points, one or more of every scene and both models, each hashed exactly (sha256
//! of every number of the outcome, as f64 bits), against the hashes in `version_guard.json`.
//! A hash that differs under the same version fails, naming the point; a bumped version fails
//! until the file is regenerated:
//!
//! ```text
//! UPDATE_VERSION_GUARD=1 cargo test --release -p yieldsweep-core --test version_guard
//! ```
//!
//! The hashes hold on every x86-64 with AVX and FMA (ARCHITECTURE.md, "Same bits on every
//! x86-64"): the one-site points use no FFT, the lattice points rustfft's AVX transforms.

use std::collections::BTreeMap;
use std::path::PathBuf;

use serde_json::{json, Value};
use sha2::{Digest, Sha256};
use yieldsweep_core::integrator::Integrator;
use yieldsweep_core::observable::scalar_named;
use yieldsweep_core::observe::Silent;
use yieldsweep_core::outcome::{Convergence, Curve, FieldMap, Outcome, Scalar};
use yieldsweep_core::potential::PotentialKind;
use yieldsweep_core::run::run_point;
use yieldsweep_core::spec::{Control, Critical, MapKind, ModelKind, PointSpec, Precision, SceneKind};
use yieldsweep_core::SOLVER_VERSION;

const UPDATE: &str = "UPDATE_VERSION_GUARD=1 cargo test --release -p yieldsweep-core --test version_guard";

fn one_site(potential: PotentialKind) -> PointSpec {
    PointSpec {
        model: Some(ModelKind::OneSite),
        alpha: Some(0.3),
        gd: Some(0.2),
        potential: Some(potential),
        transient_strain: Some(1.0),
        window_strain: Some(4.0),
        series_points: Some(20),
        ..Default::default()
    }
}

fn lattice(scene: SceneKind) -> PointSpec {
    PointSpec {
        scene: Some(scene),
        model: Some(ModelKind::Lattice),
        alpha: Some(0.3),
        l: Some(16),
        transient_strain: Some(0.2),
        window_strain: Some(0.3),
        series_points: Some(20),
        ..Default::default()
    }
}

/// The check points, by name: short runs that reach every scene, both models and controls, the
/// three potentials, both integrators and lattice precisions, a search for the steady state,
/// replicas and maps.
fn check_points() -> Vec<(&'static str, PointSpec)> {
    let searched = PointSpec {
        transient_strain: None,
        window_strain: None,
        min_strain: Some(0.2),
        max_strain: Some(0.8),
        replicas: Some(2),
        precision: Some(Precision::F32),
        ..lattice(SceneKind::SteadyState)
    };
    vec![
        ("one_site_smooth", one_site(PotentialKind::Smooth)),
        ("one_site_cuspy_heun", PointSpec { integrator: Some(Integrator::Heun), ..one_site(PotentialKind::Cuspy) }),
        ("one_site_stochastic", PointSpec { b: Some(3.0), p: Some(0.5), ..one_site(PotentialKind::Stochastic) }),
        (
            "one_site_stress",
            PointSpec {
                control: Some(Control::Stress),
                sigma: Some(1.1),
                gd: None,
                transient_strain: None,
                window_strain: None,
                transient_time: Some(10.0),
                window_time: Some(40.0),
                ..one_site(PotentialKind::Smooth)
            },
        ),
        (
            "one_site_flow_curve",
            PointSpec {
                scene: Some(SceneKind::OneSiteFlowCurve),
                alpha: Some(0.0),
                gd: Some(0.5),
                potential: None,
                ..one_site(PotentialKind::Smooth)
            },
        ),
        (
            "local_friction_quasi_static",
            PointSpec { scene: Some(SceneKind::LocalFriction), alpha: Some(0.2), p: Some(0.5), ..Default::default() },
        ),
        (
            "local_friction_flow",
            PointSpec {
                scene: Some(SceneKind::LocalFriction),
                critical: Some(Critical::Flow),
                alpha: Some(0.3),
                gd: Some(0.05),
                transient_strain: Some(2.0),
                window_strain: Some(10.0),
                series_points: Some(20),
                ..Default::default()
            },
        ),
        (
            "lattice_steady_f64_maps",
            PointSpec {
                maps: Some(vec![MapKind::AccumulatedE2, MapKind::E1, MapKind::Activity]),
                ..lattice(SceneKind::SteadyState)
            },
        ),
        ("lattice_steady_f32_searched", searched),
        (
            "lattice_steady_stress",
            PointSpec {
                control: Some(Control::Stress),
                sigma: Some(1.5),
                transient_strain: None,
                window_strain: None,
                transient_time: Some(5.0),
                window_time: Some(10.0),
                ..lattice(SceneKind::SteadyState)
            },
        ),
        ("lattice_flow_curve", PointSpec { gd: Some(0.1), ..lattice(SceneKind::FlowCurve) }),
        ("lattice_failure_envelope", PointSpec { p: Some(0.5), gd: Some(0.05), ..lattice(SceneKind::FailureEnvelope) }),
        ("lattice_slip", PointSpec { windows: Some(2), ..lattice(SceneKind::SlipOrientation) }),
        ("lattice_non_uniform", lattice(SceneKind::NonUniformYielding)),
        (
            "lattice_annealed",
            PointSpec {
                gd: Some(0.05),
                prep_strain: Some(0.2),
                anneal_time: Some(2.0),
                load_strain: Some(0.3),
                transient_strain: None,
                window_strain: None,
                ..lattice(SceneKind::Annealed)
            },
        ),
    ]
}

/// Every number and word of an outcome's results, in a fixed order, into sha256. The
/// destructuring names every field, so a field added to an outcome fails to compile here
/// until it is hashed too. The spec and version are left out: they are the point's key.
struct Hasher(Sha256);

impl Hasher {
    fn num(&mut self, x: f64) {
        self.0.update(x.to_bits().to_le_bytes());
    }
    fn count(&mut self, n: u64) {
        self.0.update(n.to_le_bytes());
    }
    fn opt(&mut self, x: Option<f64>) {
        self.count(u64::from(x.is_some()));
        x.into_iter().for_each(|x| self.num(x));
    }
    fn text(&mut self, s: &str) {
        self.count(s.len() as u64);
        self.0.update(s.as_bytes());
    }

    fn outcome(mut self, o: &Outcome) -> String {
        let Outcome { solver_version: _, spec: _, seed, scalars, convergence, warnings, steps, series, maps, curves } =
            o;
        self.count(*seed);
        self.count(*steps);
        self.count(scalars.len() as u64);
        for Scalar { name, value, error, tau, n_eff, systematic } in scalars {
            self.text(name);
            self.num(*value);
            [*error, *tau, *n_eff, *systematic].into_iter().for_each(|x| self.opt(x));
        }
        self.count(u64::from(convergence.is_some()));
        if let Some(c) = convergence {
            let Convergence {
                converged,
                unit,
                equilibration,
                run,
                budget,
                replicas,
                window,
                target_met,
                stopped,
                stop_chance,
            } = c;
            self.count(u64::from(*converged));
            self.text(unit);
            [*equilibration, *run, *budget, window[0], window[1], *stop_chance].into_iter().for_each(|x| self.num(x));
            self.count(u64::from(*replicas));
            self.count(target_met.map_or(2, u64::from));
            self.text(stopped);
        }
        self.count(warnings.len() as u64);
        warnings.iter().for_each(|w| self.text(w));
        self.count(series.len() as u64);
        series.iter().flat_map(|r| r.values()).for_each(|x| self.num(x));
        self.count(maps.len() as u64);
        for FieldMap { name, l, values } in maps {
            self.text(name);
            self.count(*l as u64);
            values.iter().for_each(|&x| self.num(x));
        }
        self.count(curves.len() as u64);
        for Curve { name, x, y, points } in curves {
            [name, x, y].into_iter().for_each(|s| self.text(s));
            points.iter().flatten().for_each(|&v| self.num(v));
        }
        self.0.finalize().iter().map(|b| format!("{b:02x}")).collect()
    }
}

fn guard_file() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/version_guard.json")
}

/// The hashes of the check points now, by name.
fn hashes_now() -> BTreeMap<String, String> {
    let points = check_points();
    let names: Vec<&str> = points.iter().map(|(n, _)| *n).collect();
    assert!(names.iter().enumerate().all(|(i, n)| !names[..i].contains(n)), "check point names repeat");
    let covered = |scene: SceneKind| points.iter().any(|(_, s)| s.scene.unwrap_or_default() == scene);
    assert!(SceneKind::ALL.into_iter().all(covered), "a scene without a check point");
    points
        .into_iter()
        .map(|(name, spec)| {
            let outcome = run_point(&spec, &mut Silent).unwrap_or_else(|e| panic!("check point {name}: {e}"));
            // A scalar a scene reports is listed once, in the registry the schema and the web read.
            let unlisted: Vec<&str> =
                outcome.scalars.iter().map(|s| s.name.as_str()).filter(|n| scalar_named(n).is_none()).collect();
            assert!(unlisted.is_empty(), "check point {name}: scalars {unlisted:?} are not in observable.rs");
            (name.to_string(), Hasher(Sha256::new()).outcome(&outcome))
        })
        .collect()
}

#[test]
fn numbers_change_only_with_the_solver_version() {
    let now = hashes_now();
    let path = guard_file();
    if std::env::var_os("UPDATE_VERSION_GUARD").is_some() {
        let file = json!({ "solver_version": SOLVER_VERSION, "points": now });
        std::fs::write(&path, serde_json::to_string_pretty(&file).unwrap() + "\n").expect("writing the guard file");
        eprintln!("wrote {} for {SOLVER_VERSION}", path.display());
        return;
    }
    let text =
        std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}; write it with {UPDATE}", path.display()));
    let file: Value = serde_json::from_str(&text).expect("the guard file is JSON");
    let version = file["solver_version"].as_str().expect("the guard file names its solver_version");
    assert!(
        version == SOLVER_VERSION,
        "SOLVER_VERSION is {SOLVER_VERSION} but {} holds the hashes of {version}: regenerate it with {UPDATE}",
        path.display()
    );
    let committed: BTreeMap<String, String> =
        serde_json::from_value(file["points"].clone()).expect("the guard file's points are names and hashes");
    let changed: Vec<&str> = now
        .iter()
        .filter(|(name, hash)| committed.get(*name).is_some_and(|c| c != *hash))
        .map(|(name, _)| name.as_str())
        .collect();
    assert!(
        changed.is_empty(),
        "the numbers of check points {changed:?} changed under SOLVER_VERSION {SOLVER_VERSION}: a point's key would \
         reuse stale results. Bump SOLVER_VERSION (the workspace version in Cargo.toml) and regenerate the hashes \
         with {UPDATE}"
    );
    let (new, gone): (Vec<&String>, Vec<&String>) = (
        now.keys().filter(|n| !committed.contains_key(*n)).collect(),
        committed.keys().filter(|n| !now.contains_key(*n)).collect(),
    );
    assert!(
        new.is_empty() && gone.is_empty(),
        "the check points changed (new {new:?}, gone {gone:?}): regenerate the hashes with {UPDATE}"
    );
}
