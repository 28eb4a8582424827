//! The worker protocol's routes (`/api/worker/*`): leases and their reports, snapshots, and the
//! states a worker uploads or starts from. Every request names its lease, checked by the store
//! (`crate::store::points::open_report`) before anything is read or written.

pub mod lease;
pub mod snapshots;
pub mod states;

use crate::http::body_limit::BodyLimit;
use crate::http::routes::Routes;

/// The protocol's routes; the uploads (snapshots, states) take bodies of at most `upload_limit`.
pub fn routes(upload_limit: BodyLimit) -> Routes {
    Routes::new()
        .merge(lease::routes())
        .merge(snapshots::routes(upload_limit.clone()))
        .merge(states::routes(upload_limit))
}
