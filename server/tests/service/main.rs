//! The service's tests, compiled into one binary: the API in-process (`api`, `protocol`,
//! `chains`, `extend`, `fits`, `metrics`, `bundle`), what sweeps cost (`cost`), unknown query
//! parameters (`queries`), access control (`auth`), sweep specs fuzzed (`fuzz`), and the real
//! binaries across processes (`processes`).

mod api;
mod auth;
mod bundle;
mod chains;
mod cost;
mod extend;
mod fits;
mod fuzz;
mod harness;
mod metrics;
mod processes;
mod protocol;
mod queries;
