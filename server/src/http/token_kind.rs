//! The two kinds of access token and how files, flags and refusals name them: below both
//! [`crate::http::auth`], which checks them, and [`crate::http::error`], whose 401 names the one needed.

/// The two kinds of token.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TokenKind {
    Api,
    Worker,
}

impl TokenKind {
    pub fn file_name(self) -> &'static str {
        match self {
            TokenKind::Api => "api.token",
            TokenKind::Worker => "worker.token",
        }
    }

    /// How a refusal names it.
    pub fn describe(self) -> &'static str {
        match self {
            TokenKind::Api => "the API token",
            TokenKind::Worker => "the worker token",
        }
    }

    pub(crate) fn label(self) -> &'static str {
        match self {
            TokenKind::Api => "api token",
            TokenKind::Worker => "worker token",
        }
    }

    pub(crate) fn source(self) -> &'static str {
        match self {
            TokenKind::Api => "--api-token / YIELDSWEEP_API_TOKEN",
            TokenKind::Worker => "--worker-token / YIELDSWEEP_WORKER_TOKEN",
        }
    }
}
