//! Measures where explicit integration of the lattice becomes unstable (MODEL.md §2): a sheared
//! sample is relaxed at gd = 0 with increasing dt, and the first dt at which the energy rises, or a
//! site overshoots its basin, is reported beside the bound `2 / lambda_max` that validation uses.
//!
//! Run: `cargo run --release -p yieldsweep-core --example stability`

use yieldsweep_core::integrator::Integrator;
use yieldsweep_core::lattice::{Lattice, LatticeParams};
use yieldsweep_core::params::{lattice_dt_bound, Drive, Dt, Material, SystemSize};

/// Largest relative energy rise over `steps` relaxation steps at `dt`, or `None` if the run
/// stopped on an overshoot.
fn relax(b: f64, alpha: f64, integrator: Integrator, dt: f64, seed: u64) -> Option<f64> {
    let m = Material::new(alpha, b, 0.0).unwrap();
    let params =
        LatticeParams::new(SystemSize::new(32).unwrap(), m, Drive::Strain { gd: 0.1 }, 0.01, integrator).unwrap();
    let mut lat: Lattice = Lattice::new(params, seed);
    while lat.strain() < 1.0 {
        lat.step().unwrap();
    }
    lat.set_drive(Drive::Strain { gd: 0.0 });
    lat.set_dt(Dt::beyond_bound_for_measurement(dt));
    let mut last = lat.energy();
    let mut worst = f64::NEG_INFINITY;
    for _ in 0..2000 {
        lat.step().ok()?;
        let e = lat.energy();
        worst = worst.max((e - last) / last.abs());
        last = e;
    }
    Some(worst)
}

fn main() {
    println!("| B | alpha | integrator | bound 2/lambda_max | first dt with energy rise (> 1e-12 rel.) or overshoot |");
    println!("|---|---|---|---|---|");
    for &(b, alpha) in &[(1.0, 0.0), (4.0, 0.0), (4.0, 0.4), (50.0, 0.0), (100.0, 0.0)] {
        for integrator in [Integrator::Euler, Integrator::Heun] {
            let bound = lattice_dt_bound(b, alpha);
            let onset = (1..=40)
                .map(|i| 0.005 + 0.0025 * i as f64)
                .find(|&dt| (1..=2).any(|seed| relax(b, alpha, integrator, dt, seed).is_none_or(|rise| rise > 1e-12)));
            let onset = onset.map_or("none below 0.105".to_string(), |dt| format!("{dt:.4}"));
            println!("| {b} | {alpha} | {integrator:?} | {bound:.4} | {onset} |");
        }
    }
}
