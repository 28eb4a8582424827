//! The public HTTP face, one module per resource. A handler parses the request, calls the store
//! (`crate::store`), the science (`crate::science`) or a view (`crate::views`), and renders the
//! answer; handlers never import each other, so what two of them share lives below them.

pub mod bundle;
pub mod compare;
pub mod export;
pub mod extend;
pub mod figures;
pub mod goal;
pub mod lifecycle;
pub mod points;
pub mod removal;
pub mod schema;
pub mod sweeps;

use crate::http::body_limit::BodyLimit;
use crate::http::routes::Routes;

/// The public API's routes; a sweep spec takes a body of at most `spec_limit`, a PATCH its own
/// (`lifecycle`).
pub fn routes(spec_limit: BodyLimit) -> Routes {
    Routes::new()
        .merge(sweeps::routes().body_limit(spec_limit))
        .merge(lifecycle::routes())
        .merge(removal::routes())
        .merge(export::routes())
        .merge(bundle::routes())
        .merge(compare::routes())
        .merge(figures::routes())
        .merge(goal::routes())
        .merge(points::routes())
        .merge(schema::routes())
        .merge(extend::routes())
}
