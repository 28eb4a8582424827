//! Access: who may call which route. Two bearer tokens, kept in the data directory: the API
//! token for everything that changes state (and for reads when `--lock-reads`), the worker token
//! for the worker protocol (`/api/worker/*`). Neither is accepted in the other's place.
//!
//! A token is compared through its sha256 digest in constant time, so neither its content nor
//! its length leaks through timing. Which token a request needs is decided by [`need`] from the
//! method and path alone, before any handler or body extractor runs: a refused request is
//! answered 401 without reading its body, and nothing changes.

use std::fmt;
use std::fs::{File, OpenOptions};
use std::io::{ErrorKind, Read, Write};
use std::os::unix::fs::{OpenOptionsExt, PermissionsExt};
use std::path::Path;
use std::str::FromStr;

use anyhow::Context;
use axum::extract::{Request, State};
use axum::http::{header, HeaderMap, Method};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use sha2::{Digest, Sha256};
use subtle::ConstantTimeEq;

use crate::http::error::ApiError;
use crate::http::token_kind::TokenKind;
use crate::{AppState, Config};

/// Shortest token accepted, from a flag, a variable or a file.
pub const MIN_TOKEN_LEN: usize = 16;

/// A token's text: at least [`MIN_TOKEN_LEN`] visible ASCII characters (it travels in an HTTP
/// header). Its `Debug` does not show it, so configs and states can be logged.
#[derive(Clone, PartialEq, Eq)]
pub struct Secret(String);

impl Secret {
    pub fn expose(&self) -> &str {
        &self.0
    }
}

impl fmt::Debug for Secret {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("Secret(..)")
    }
}

impl FromStr for Secret {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        if s.len() < MIN_TOKEN_LEN {
            return Err(format!("a token needs at least {MIN_TOKEN_LEN} characters, got {}", s.len()));
        }
        if !s.bytes().all(|b| b.is_ascii_graphic()) {
            return Err("a token is visible ASCII only (no spaces, no control characters)".into());
        }
        Ok(Secret(s.to_string()))
    }
}

/// A token the server accepts.
#[derive(Debug, Clone)]
pub struct Token {
    secret: Secret,
    digest: [u8; 32],
}

impl Token {
    pub fn new(secret: Secret) -> Token {
        let digest = Sha256::digest(secret.expose().as_bytes()).into();
        Token { secret, digest }
    }

    pub fn secret(&self) -> &Secret {
        &self.secret
    }

    /// Whether `presented` is this token, in time independent of both.
    pub fn matches(&self, presented: &str) -> bool {
        let digest: [u8; 32] = Sha256::digest(presented.as_bytes()).into();
        digest.ct_eq(&self.digest).into()
    }
}

/// The server's two tokens.
#[derive(Debug, Clone)]
pub struct Tokens {
    pub api: Token,
    pub worker: Token,
}

impl Tokens {
    /// Each token from its flag or variable if given (no file written), else from its file in
    /// the data directory, generated there (mode 0600) if missing. Returns the lines to print
    /// at start: a generated token is printed once, in full; later starts name only the file.
    pub fn ensure(config: &Config) -> anyhow::Result<(Tokens, Vec<String>)> {
        let mut notes = Vec::new();
        let mut one = |kind: TokenKind, given: &Option<Secret>| -> anyhow::Result<Token> {
            let (secret, note) = match given {
                Some(s) => (s.clone(), format!("{}: given by {}", kind.label(), kind.source())),
                None => load_or_generate(&config.data_dir.join(kind.file_name()), kind)?,
            };
            notes.push(note);
            Ok(Token::new(secret))
        };
        let tokens = Tokens {
            api: one(TokenKind::Api, &config.api_token)?,
            worker: one(TokenKind::Worker, &config.worker_token)?,
        };
        Ok((tokens, notes))
    }

    pub fn get(&self, kind: TokenKind) -> &Token {
        match kind {
            TokenKind::Api => &self.api,
            TokenKind::Worker => &self.worker,
        }
    }
}

/// Reads the token in `path`, or creates the file with a fresh one (32 bytes from the OS, as 64
/// hex characters and a newline). `create_new` neither follows a symlink planted at `path` nor
/// overwrites a file another process made first.
fn load_or_generate(path: &Path, kind: TokenKind) -> anyhow::Result<(Secret, String)> {
    match OpenOptions::new().write(true).create_new(true).mode(0o600).open(path) {
        Ok(mut file) => {
            let mut bytes = [0u8; 32];
            getrandom::getrandom(&mut bytes).map_err(|e| anyhow::anyhow!("reading OS randomness: {e}"))?;
            let hex: String = bytes.iter().map(|b| format!("{b:02x}")).collect();
            file.write_all(format!("{hex}\n").as_bytes())
                .and_then(|()| file.sync_all())
                .with_context(|| format!("writing {}", path.display()))?;
            let note = format!("{} (saved in {}): {hex}", kind.label(), path.display());
            Ok((Secret(hex), note))
        }
        Err(e) if e.kind() == ErrorKind::AlreadyExists => {
            let mut text = String::new();
            let mut file = File::open(path).with_context(|| format!("opening {}", path.display()))?;
            file.read_to_string(&mut text).with_context(|| format!("reading {}", path.display()))?;
            let mode = file.metadata()?.permissions().mode();
            if mode & 0o077 != 0 {
                tracing::warn!(path = %path.display(), mode = format!("{:o}", mode & 0o777), "token file is readable by others: chmod 600 it");
            }
            let secret = text.trim().parse::<Secret>().map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
            Ok((secret, format!("{}: in {}", kind.label(), path.display())))
        }
        Err(e) => Err(anyhow::Error::from(e).context(format!("creating {}", path.display()))),
    }
}

/// What a request needs, from its method and path.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Need {
    Nothing,
    Token(TokenKind),
}

/// The access policy: the worker protocol needs the worker token; any other method than GET or
/// HEAD needs the API token (so a route added later is closed until said otherwise); reads of
/// the API and `/metrics` need the API token when `lock_reads`. The dashboard's static files,
/// its example specs and `/healthz` are always open.
pub fn need(method: &Method, path: &str, lock_reads: bool) -> Need {
    let read = method == Method::GET || method == Method::HEAD;
    let locked_read = lock_reads && (path.starts_with("/api/") || path == "/metrics");
    if path == "/api/worker" || path.starts_with("/api/worker/") {
        Need::Token(TokenKind::Worker)
    } else if !read || locked_read {
        Need::Token(TokenKind::Api)
    } else {
        Need::Nothing
    }
}

/// The token of `Authorization: Bearer <token>`, if any.
fn bearer(headers: &HeaderMap) -> Option<&str> {
    let value = headers.get(header::AUTHORIZATION)?.to_str().ok()?;
    let (scheme, token) = value.split_once(' ')?;
    scheme.eq_ignore_ascii_case("bearer").then(|| token.trim())
}

/// The `?token=` of the event stream: a browser's `EventSource` cannot send headers, so with
/// locked reads the dashboard passes the API token in the query of `/api/events`, and of no other
/// route. (The server's logs record paths, never queries.)
fn query_token(path: &str, query: Option<&str>) -> Option<String> {
    if path != "/api/events" {
        return None;
    }
    query?.split('&').find_map(|pair| pair.strip_prefix("token=")).map(percent_decode)
}

/// `%XX` escapes decoded (what `encodeURIComponent` makes of a token's `&`, `+`, `%`...).
fn percent_decode(text: &str) -> String {
    let bytes = text.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        let escaped = (bytes[i] == b'%')
            .then(|| text.get(i + 1..i + 3))
            .flatten()
            .filter(|hex| hex.bytes().all(|b| b.is_ascii_hexdigit()))
            .and_then(|hex| u8::from_str_radix(hex, 16).ok());
        match escaped {
            Some(b) => {
                out.push(b);
                i += 3;
            }
            None => {
                out.push(bytes[i]);
                i += 1;
            }
        }
    }
    String::from_utf8_lossy(&out).into_owned()
}

/// Whether the request is a dry run of a submission (`POST /api/sweeps?dry_run=true`): it writes
/// nothing, so it is open as a read is (and needs the API token as reads do with `--lock-reads`).
fn dry_run(method: &Method, path: &str, query: Option<&str>) -> bool {
    method == Method::POST && path == "/api/sweeps" && query.is_some_and(|q| q.split('&').any(|p| p == "dry_run=true"))
}

/// The middleware that applies [`need`] to every request.
pub async fn guard(State(state): State<AppState>, request: Request, next: Next) -> Response {
    let uri = request.uri();
    let method = if dry_run(request.method(), uri.path(), uri.query()) { &Method::GET } else { request.method() };
    let Need::Token(kind) = need(method, uri.path(), state.config.lock_reads) else {
        return next.run(request).await;
    };
    let token = state.tokens.get(kind);
    let accepted = bearer(request.headers()).is_some_and(|t| token.matches(t))
        || (kind == TokenKind::Api
            && query_token(request.uri().path(), request.uri().query()).is_some_and(|t| token.matches(&t)));
    if accepted {
        next.run(request).await
    } else {
        tracing::warn!(method = %request.method(), path = request.uri().path(), needs = kind.label(), "refused: no valid token");
        ApiError::Unauthorized(kind).into_response()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_route_needs_its_token() {
        let (get, post, delete) = (Method::GET, Method::POST, Method::DELETE);
        let worker = Need::Token(TokenKind::Worker);
        let api = Need::Token(TokenKind::Api);
        for (method, path, open, locked) in [
            (&post, "/api/sweeps", api, api),
            (&post, "/api/sweeps/1/cancel", api, api),
            (&delete, "/api/sweeps/1", api, api),
            (&post, "/api/worker/lease", worker, worker),
            (&post, "/api/worker/points/1/result", worker, worker),
            (&get, "/api/worker/lease", worker, worker),
            (&get, "/api/sweeps", Need::Nothing, api),
            (&get, "/api/sweeps/1/results.csv", Need::Nothing, api),
            (&get, "/api/events", Need::Nothing, api),
            (&get, "/metrics", Need::Nothing, api),
            (&get, "/healthz", Need::Nothing, Need::Nothing),
            (&get, "/", Need::Nothing, Need::Nothing),
            (&get, "/sweeps/1", Need::Nothing, Need::Nothing),
            (&get, "/assets/app.js", Need::Nothing, Need::Nothing),
            (&get, "/examples", Need::Nothing, Need::Nothing),
            (&post, "/healthz", api, api),
        ] {
            assert_eq!(need(method, path, false), open, "{method} {path}");
            assert_eq!(need(method, path, true), locked, "{method} {path} with locked reads");
        }
    }

    #[test]
    fn tokens_match_only_themselves() {
        let token = Token::new("0123456789abcdef0123".parse().unwrap());
        assert!(token.matches("0123456789abcdef0123"));
        for other in ["", "0123456789abcdef012", "0123456789abcdef01234", "1123456789abcdef0123"] {
            assert!(!token.matches(other), "{other}");
        }
        assert!("short".parse::<Secret>().is_err());
        assert!("sixteen chars ok".parse::<Secret>().is_err(), "spaces are refused");
        assert_eq!(format!("{:?}", token.secret()), "Secret(..)");
    }

    #[test]
    fn bearer_and_query_tokens_are_read_where_they_may_be() {
        let mut headers = HeaderMap::new();
        headers.insert(header::AUTHORIZATION, "Bearer abc".parse().unwrap());
        assert_eq!(bearer(&headers), Some("abc"));
        headers.insert(header::AUTHORIZATION, "Basic abc".parse().unwrap());
        assert_eq!(bearer(&headers), None);
        assert_eq!(query_token("/api/events", Some("x=1&token=abc")).as_deref(), Some("abc"));
        assert_eq!(query_token("/api/events", Some("token=a%26b%2")).as_deref(), Some("a&b%2"));
        assert_eq!(query_token("/api/sweeps", Some("token=abc")), None);
    }
}
