//! Solver for E. A. Jagla's mesoscopic model of amorphous plasticity with volume-shear coupling.
//!
//! The crate does no IO. It holds the models ([`one_site`], [`lattice`]), their pieces
//! ([`coupling`], [`basins`], [`potential`], [`projection`]), the validated parameter types
//! ([`params`]), the point specification ([`spec`]), the observables a steady state averages
//! ([`observable`]) and the scenes that run a point and hand results to an [`observe::Observer`]
//! ([`run`]). Equations and sign choices: `docs/MODEL.md`.

pub mod analysis;
pub mod basins;
pub mod coupling;
pub mod forces;
pub mod integrator;
pub mod lattice;
pub mod npy;
pub mod observable;
pub mod observe;
pub mod one_site;
pub mod outcome;
pub mod params;
pub mod potential;
pub mod preset;
pub mod projection;
pub mod real;
pub mod rng;
pub mod run;
pub mod scenes;
pub mod simd;
pub mod snapshot;
pub mod spec;
pub mod stats;

/// Version of the numerics. Every stored result carries it; bump it whenever a change can alter
/// a number a point produces.
pub const SOLVER_VERSION: &str = concat!("yieldsweep-core/", env!("CARGO_PKG_VERSION"));
