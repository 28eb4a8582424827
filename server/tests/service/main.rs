//! The service's tests, compiled into one binary: the API in-process (`api`, `protocol`,
//! `chains`, `extend`, `fits`, `metrics`, `bundle`, `lifecycle`, `compare`), goal sweeps and
//! their rounds (`goals`), what a goal sweep shows (`goal_view`), every response against the OpenAPI document (`conformance`), what
//! sweeps cost (`cost`), what a running point shows (`live`), unknown query parameters
//! (`queries`), access control (`auth`), the security
//! headers and the Host check (`security`), sweep specs fuzzed (`fuzz`), the reference tables of
//! `docs/` against the routes and the schema (`docs`), and the real binaries across processes
//! (`processes`).

mod api;
mod auth;
mod bundle;
mod chains;
mod compare;
mod conformance;
mod cost;
mod docs;
mod edges;
mod extend;
mod fits;
mod fuzz;
mod goal_view;
mod goals;
mod harness;
mod lifecycle;
mod live;
mod metrics;
mod processes;
mod protocol;
mod queries;
mod security;
