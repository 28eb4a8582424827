//! The SQLite database: opened in WAL mode with its migrations applied, behind two pools.
//!
//! All writes go through `write`, a pool of exactly one connection: the server is the only writer
//! and its writes are serialised, so a transaction that reads then writes (leasing!) can never
//! lose the race for SQLite's write lock that plain deferred transactions lose under load.
//! Readers use `read` and, under WAL, never block the writer.

use std::path::Path;
use std::str::FromStr;
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use anyhow::Context;
use sqlx::sqlite::{SqliteConnectOptions, SqliteJournalMode, SqlitePool, SqlitePoolOptions, SqliteSynchronous};

#[derive(Debug, Clone)]
pub struct Db {
    pub read: SqlitePool,
    pub write: SqlitePool,
}

impl Db {
    /// Opens (creating if missing) the database at `path` and applies pending migrations. A new
    /// database file is created readable by its owner only (mode 0600); SQLite gives its `-wal`
    /// and `-shm` files the same mode.
    pub async fn open(path: &Path) -> anyhow::Result<Db> {
        if !path.exists() {
            use std::os::unix::fs::OpenOptionsExt;
            std::fs::OpenOptions::new()
                .write(true)
                .create_new(true)
                .mode(0o600)
                .open(path)
                .with_context(|| format!("creating {}", path.display()))?;
        }
        let options = SqliteConnectOptions::from_str("sqlite:")?
            .filename(path)
            .create_if_missing(true)
            .journal_mode(SqliteJournalMode::Wal)
            .synchronous(SqliteSynchronous::Normal)
            .busy_timeout(Duration::from_secs(30))
            .foreign_keys(true);
        let write = SqlitePoolOptions::new()
            .max_connections(1)
            .connect_with(options.clone())
            .await
            .with_context(|| format!("opening {}", path.display()))?;
        sqlx::migrate!("../migrations").run(&write).await.context("applying migrations")?;
        let read = SqlitePoolOptions::new().max_connections(4).connect_with(options.read_only(true)).await?;
        Ok(Db { read, write })
    }
}

/// Now, in Unix milliseconds (the database's unit of time).
pub fn now_ms() -> i64 {
    SystemTime::now().duration_since(UNIX_EPOCH).map_or(0, |d| d.as_millis() as i64)
}
