//! The service's tests, compiled into one binary: the API in-process (`api`, `protocol`,
//! `chains`, `extend`, `fits`, `metrics`, `lifecycle`, `compare`), access control (`auth`), sweep
//! specs fuzzed (`fuzz`), and the real binaries across processes (`processes`).

mod api;
mod auth;
mod chains;
mod compare;
mod extend;
mod fits;
mod fuzz;
mod harness;
mod lifecycle;
mod metrics;
mod processes;
mod protocol;
