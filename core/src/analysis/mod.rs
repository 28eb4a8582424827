//! Analysis of results: the angle of maximum correlation of slip, fits (Herschel-Bulkley,
//! weighted lines), shear-band width and non-uniformity measures, and the verdicts of the paper's
//! relations on them. Pure functions of numbers.

pub mod band;
pub mod correlation;
pub mod fit;
pub mod relations;
pub mod sweep;
