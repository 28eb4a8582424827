//! The sweep-level science, computed from the stored points on every request: the fits and the
//! figure's data, the friction angles the slip theories take, what points cost, and goal sweeps
//! (`planner`, pure, and `goals`, which feeds it and queues its rounds; `forecast`, a goal's
//! expected cost for the dry run). No HTTP here.

pub mod cost;
pub mod fits;
pub mod forecast;
pub mod friction;
pub mod goals;
pub mod planner;
pub mod points;
