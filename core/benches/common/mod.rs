//! What the step benches share: the warmed lattice they time.

use yieldsweep_core::integrator::Integrator;
use yieldsweep_core::lattice::{Lattice, LatticeParams, Parallelism};
use yieldsweep_core::params::{Drive, Material, SystemSize};
use yieldsweep_core::real::Real;

/// The sizes every step bench reports.
pub const SIZES: [usize; 5] = [64, 128, 256, 512, 1024];

/// Warm-up strain driven at gd = 1 (cheap in steps, still stable at dt = 0.01): past the first
/// basin jumps, which start once shear offsets reach the smallest half-width, 0.5.
const WARM_UP_STRAIN: f64 = 0.8;

/// An `l x l` lattice at alpha 0.3, B 4, dt 0.01 (Euler), strained past its first plastic events
/// and then set to gd = 0.1: the state every step bench times.
pub fn warm_lattice<R: Real>(l: usize, parallelism: Parallelism) -> Lattice<R> {
    warm_lattice_at(0.3, l, parallelism)
}

/// [`warm_lattice`] at another `alpha`.
pub fn warm_lattice_at<R: Real>(alpha: f64, l: usize, parallelism: Parallelism) -> Lattice<R> {
    let m = Material::new(alpha, 4.0, 0.0).unwrap();
    let size = SystemSize::new(l as i64).unwrap();
    let params = LatticeParams::new(size, m, Drive::strain(1.0).unwrap(), 0.01, Integrator::Euler).unwrap();
    Lattice::with_parallelism(params, 1, parallelism).with_own_threads(|mut lat| {
        while lat.strain() < WARM_UP_STRAIN {
            lat.step().unwrap();
        }
        assert!(lat.jumps > 0, "warm-up made no plastic events at L = {l}");
        lat.set_drive(Drive::strain(0.1).unwrap());
        lat
    })
}
