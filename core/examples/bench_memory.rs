//! Memory of a lattice per site, and proof that L = 2048 steps: builds lattices of several
//! sizes, counts their buffers ([`Lattice::buffer_bytes`]), and times a few steps of the
//! largest. Prints one JSON object per size, for `scripts/bench-report` (`peak_rss_bytes` is 0
//! where `/proc` is missing).
//!
//! Usage: `cargo run --release -p yieldsweep-core --example bench_memory [--f32] [L ...]`
//! (default 64 128 256 512 1024 2048; `--f32`: single-precision rates, [`Lattice<f32>`]). Run
//! each precision in its own process, so that the peak resident set is that of one precision.

use std::time::Instant;

use yieldsweep_core::integrator::Integrator;
use yieldsweep_core::lattice::{Lattice, LatticeParams};
use yieldsweep_core::params::{Drive, Material, SystemSize};
use yieldsweep_core::real::Real;

/// Steps timed at each size: enough to show the step works, not a benchmark (criterion is).
const STEPS: u32 = 5;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let single = args.iter().any(|a| a == "--f32");
    let sizes: Vec<i64> =
        args.iter().filter(|a| *a != "--f32").map(|a| a.parse().expect("L must be an integer")).collect();
    let sizes = if sizes.is_empty() { vec![64, 128, 256, 512, 1024, 2048] } else { sizes };
    if single {
        measure::<f32>(&sizes);
    } else {
        measure::<f64>(&sizes);
    }
}

fn measure<R: Real>(sizes: &[i64]) {
    let m = Material::new(0.3, 4.0, 0.0).expect("valid material");
    for &l in sizes {
        let size = SystemSize::new(l).expect("valid L");
        let params = LatticeParams::new(size, m, Drive::strain(0.1).expect("valid gd"), 0.01, Integrator::Euler)
            .expect("valid parameters");
        let mut lat = Lattice::<R>::new(params, 1);
        let start = Instant::now();
        for _ in 0..STEPS {
            lat.step().expect("a stable step");
        }
        let per_step = start.elapsed().as_secs_f64() / f64::from(STEPS);
        let bytes = lat.buffer_bytes();
        let sites = size.sites();
        println!(
            "{{\"l\": {l}, \"precision\": \"{}\", \"buffer_bytes\": {bytes}, \"bytes_per_site\": {:.2}, \"seconds_per_step\": {per_step:.5}, \"peak_rss_bytes\": {}}}",
            R::NAME,
            bytes as f64 / sites as f64,
            peak_rss_bytes().unwrap_or(0)
        );
    }
}

/// The process's peak resident set (Linux `VmHWM`), to check the buffer count against the
/// operating system's; sizes run in increasing order, so after each size it is that size's peak.
fn peak_rss_bytes() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
}
