//! Analysis of results: the angle of maximum correlation of slip, fits (Herschel-Bulkley,
//! weighted lines), shear-band width and non-uniformity measures, the peak of a noisy curve, and
//! the verdicts of the paper's relations on them. Pure functions of numbers.

pub mod band;
pub mod correlation;
pub mod fit;
pub mod peak;
pub mod relations;
pub mod sweep;
