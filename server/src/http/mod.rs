//! What every route shares: the route list, the API error, the token guard and its token kinds,
//! body limits, the query guard, the security headers and the Host check, the dashboard's pages,
//! the event stream and the metrics.

pub mod auth;
pub mod body_limit;
pub mod dashboard;
pub mod error;
pub mod events;
pub mod metrics;
pub mod query;
pub mod routes;
pub mod security;
pub mod token_kind;
