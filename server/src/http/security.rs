//! What every response says to the browser about how the page may be used, and which `Host`
//! names the server answers to: the outermost layer of [`crate::app`].
//!
//! The headers: a strict `Content-Security-Policy` (scripts only from this server, none inline:
//! a value an attacker got into a page cannot run), `X-Content-Type-Options: nosniff` (a CSV or
//! SVG is never read as script), no framing (`frame-ancestors 'none'` and the older
//! `X-Frame-Options: DENY`: the pages keep the API token in web storage, so they must not be
//! shown inside another site's page), and `Referrer-Policy: no-referrer` (a URL that carries the
//! event stream's `?token=` is not sent on).
//!
//! The Host check: a page from another site cannot read this server's answers, unless its own
//! name is made to point at 127.0.0.1 after it loaded (DNS rebinding); the browser then sends
//! that name in `Host`. A server bound to a loopback address therefore answers only to the names
//! of loopback (`localhost`, `127.0.0.1`, `[::1]`), its bind address, and `--allowed-hosts`; one
//! bound to another address checks only when `--allowed-hosts` is given. The port is not
//! compared: the name is what a rebinding page cannot fake. A request without a `Host` (HTTP/1.0,
//! in-process tests) comes from no browser and passes.

use std::net::IpAddr;

use axum::extract::{Request, State};
use axum::http::{header, HeaderValue, StatusCode};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use axum::Json;

use crate::http::error::ErrorBody;
use crate::AppState;

/// Scripts and styles from this server only; no inline script, no `eval`. Styles may be inline:
/// Observable Plot writes a `<style>` element into every chart and positions marks with style
/// attributes, and the legend's swatches take their colour from one. Maps are drawn as `data:`
/// images and downloads handed over as `blob:` URLs.
pub const CONTENT_SECURITY_POLICY: &str = "default-src 'self'; script-src 'self'; \
    style-src 'self' 'unsafe-inline'; img-src 'self' data: blob:; connect-src 'self'; font-src 'self'; \
    object-src 'none'; base-uri 'none'; form-action 'self'; frame-ancestors 'none'";

/// The headers set on every response, unless its handler set them already.
const HEADERS: [(header::HeaderName, &str); 4] = [
    (header::CONTENT_SECURITY_POLICY, CONTENT_SECURITY_POLICY),
    (header::X_CONTENT_TYPE_OPTIONS, "nosniff"),
    (header::X_FRAME_OPTIONS, "DENY"),
    (header::REFERRER_POLICY, "no-referrer"),
];

/// The names a request's `Host` may carry, lower case; `None` when any is answered.
pub fn allowed_hosts(bind: IpAddr, extra: &[String]) -> Option<Vec<String>> {
    if !bind.is_loopback() && extra.is_empty() {
        return None;
    }
    let mut names: Vec<String> = ["localhost", "127.0.0.1", "::1"].map(String::from).into();
    if !bind.is_unspecified() {
        names.push(bind.to_string());
    }
    names.extend(extra.iter().map(|h| host_name(h).to_ascii_lowercase()));
    names.sort();
    names.dedup();
    Some(names)
}

/// The name part of a `Host` value: `[::1]:8080` is `::1`, `example.org:80` is `example.org`.
fn host_name(host: &str) -> &str {
    if let Some(rest) = host.strip_prefix('[') {
        return rest.split(']').next().unwrap_or(rest);
    }
    match host.rsplit_once(':') {
        Some((name, port)) if port.bytes().all(|b| b.is_ascii_digit()) => name,
        _ => host,
    }
}

/// The Host check, then the response with the security headers.
pub async fn guard(State(state): State<AppState>, request: Request, next: Next) -> Response {
    let host = request.headers().get(header::HOST).map(|h| h.to_str().unwrap_or("").to_owned());
    let allowed = allowed_hosts(state.config.bind.ip(), &state.config.allowed_hosts);
    let mut response = match (host, allowed) {
        (Some(host), Some(names)) if !names.iter().any(|n| n.eq_ignore_ascii_case(host_name(&host))) => {
            refused(&host, &names)
        }
        _ => next.run(request).await,
    };
    let headers = response.headers_mut();
    for (name, value) in HEADERS {
        headers.entry(name).or_insert(HeaderValue::from_static(value));
    }
    response
}

/// 403 naming the `Host` and the names allowed; nothing was read or written.
fn refused(host: &str, names: &[String]) -> Response {
    let body = ErrorBody {
        error: format!(
            "this server does not answer to the host name {host:?} (a page of another site may have \
             pointed its name at this address); start it with --allowed-hosts to add a name"
        ),
        field: Some("host".into()),
        allowed: Some(Some(names.join(", "))),
    };
    (StatusCode::FORBIDDEN, Json(body)).into_response()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_host_name_drops_the_port_and_brackets() {
        assert_eq!(host_name("localhost:8080"), "localhost");
        assert_eq!(host_name("[::1]:8080"), "::1");
        assert_eq!(host_name("[::1]"), "::1");
        assert_eq!(host_name("example.org"), "example.org");
    }

    #[test]
    fn loopback_binds_check_and_others_only_when_asked() {
        let loopback: IpAddr = "127.0.0.1".parse().unwrap();
        let names = allowed_hosts(loopback, &["Lab.Example:8080".into()]).unwrap();
        assert_eq!(names, ["127.0.0.1", "::1", "lab.example", "localhost"]);
        let any: IpAddr = "0.0.0.0".parse().unwrap();
        assert_eq!(allowed_hosts(any, &[]), None);
        assert_eq!(
            allowed_hosts(any, &["lab.example".into()]).unwrap(),
            ["127.0.0.1", "::1", "lab.example", "localhost"]
        );
        let lan: IpAddr = "192.168.1.5".parse().unwrap();
        assert!(allowed_hosts(lan, &["x".into()]).unwrap().contains(&"192.168.1.5".to_string()));
    }
}
