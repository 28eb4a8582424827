//! The service's tests, compiled into one binary: the API in-process (`api`, `protocol`,
//! `chains`, `extend`, `fits`, `metrics`, `bundle`, `lifecycle`, `compare`), what sweeps cost
//! (`cost`), unknown query parameters (`queries`), access control (`auth`), sweep specs fuzzed
//! (`fuzz`), and the real binaries across processes (`processes`).

mod api;
mod auth;
mod bundle;
mod chains;
mod compare;
mod cost;
mod extend;
mod fits;
mod fuzz;
mod harness;
mod lifecycle;
mod metrics;
mod processes;
mod protocol;
mod queries;
