//! The service's tests, compiled into one binary: the API in-process (`api`, `protocol`), and
//! the real binaries across processes (`processes`).

mod api;
mod fits;
mod harness;
mod processes;
mod protocol;
