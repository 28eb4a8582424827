//! Steps per second of the one-site model, alone and vectorised across points.
//!
//! - `one_site/steps/1000`: one model ([`OneSite::step`]), 1000 steps per iteration.
//! - `one_site_batch/LANES`: a [`OneSiteBatch`] of `LANES` models (8, 64, 512) stepped in lockstep,
//!   100 steps per iteration.
//!
//! Every model: stochastic potential, Euler, strain control at gd 0.1 through k = 0.1, alpha 0.3,
//! B 1, dt 0.01, warmed up past its first basin jumps. Throughput is in model-steps, so criterion's
//! `elem/s` is steps per second and the two compare directly. `scripts/bench-report` turns the
//! medians into `docs/PERFORMANCE.md`.

use std::time::Duration;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use yieldsweep_core::integrator::Integrator;
use yieldsweep_core::one_site::batch::OneSiteBatch;
use yieldsweep_core::one_site::{OneSite, OneSiteParams};
use yieldsweep_core::params::{Drive, Material};
use yieldsweep_core::potential::PotentialKind;

const LANES: [usize; 3] = [8, 64, 512];

/// A model driven to a strain of 100, where the spring stress has reached the basins' yield
/// stresses and jumps have begun; `seed` varies the basins between lanes.
fn warm_model(seed: u64) -> OneSite {
    let m = Material::new(0.3, 1.0, 0.0).unwrap();
    let params =
        OneSiteParams::new(m, PotentialKind::Stochastic, Drive::strain(0.1).unwrap(), 0.1, 0.01, Integrator::Euler)
            .unwrap();
    let mut model = OneSite::new(params, seed);
    while model.strain() < 100.0 {
        model.step();
    }
    assert!(model.jumps > 0, "warm-up made no basin jumps");
    model
}

fn config<'a>(c: &'a mut Criterion, name: &str) -> criterion::BenchmarkGroup<'a, criterion::measurement::WallTime> {
    let mut g = c.benchmark_group(name);
    g.sample_size(10).warm_up_time(Duration::from_millis(500)).measurement_time(Duration::from_secs(2));
    g
}

fn one_site(c: &mut Criterion) {
    const STEPS: u64 = 1000;
    let mut g = config(c, "one_site");
    let mut model = warm_model(1);
    g.throughput(Throughput::Elements(STEPS));
    g.bench_function(BenchmarkId::new("steps", STEPS), |b| {
        b.iter(|| {
            for _ in 0..STEPS {
                criterion::black_box(model.step());
            }
        })
    });
    g.finish();
}

fn one_site_batch(c: &mut Criterion) {
    const STEPS: u64 = 100;
    let mut g = config(c, "one_site_batch");
    for lanes in LANES {
        let mut batch = OneSiteBatch::with_capacity(lanes);
        for seed in 0..lanes as u64 {
            batch.push(warm_model(seed + 1));
        }
        g.throughput(Throughput::Elements(STEPS * lanes as u64));
        g.bench_function(BenchmarkId::from_parameter(lanes), |b| {
            b.iter(|| {
                for _ in 0..STEPS {
                    batch.step();
                }
                criterion::black_box(batch.e2(0))
            })
        });
    }
    g.finish();
}

criterion_group!(benches, one_site, one_site_batch);
criterion_main!(benches);
