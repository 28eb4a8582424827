//! The solver's one random number generator: ChaCha8, seeded from the point's seed.
//!
//! ChaCha is portable and its stream is fixed by the algorithm, so the same seed gives the same
//! basins on every machine; independent streams keep draws for different purposes apart.

use rand::SeedableRng;
pub use rand_chacha::ChaCha8Rng as SolverRng;

/// Purposes that draw random numbers, each with its own stream.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stream {
    /// Basin widths at start and at every jump.
    Basins = 1,
}

/// The generator for `seed` and `stream`.
pub fn solver_rng(seed: u64, stream: Stream) -> SolverRng {
    replica_rng(seed, stream, 0)
}

/// The generator of replica `replica` of a point seeded `seed`: its own stream of the same key,
/// so replicas are independent and replica 0 is the point's [`solver_rng`].
pub fn replica_rng(seed: u64, stream: Stream, replica: u32) -> SolverRng {
    let mut rng = SolverRng::seed_from_u64(seed);
    rng.set_stream(stream as u64 | u64::from(replica) << 32);
    rng
}
