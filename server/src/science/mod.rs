//! The sweep-level science, computed from the stored points on every request: the fits and the
//! figure's data, the friction angles the slip theories take, what points cost, and the planner of goal sweeps. No HTTP here.

pub mod cost;
pub mod fits;
pub mod friction;
pub mod planner;
pub mod points;
