//! The statuses of points and sweeps, as the `points.status` column stores them and the API
//! and the events name them (the lifecycle of ARCHITECTURE.md's server invariants). A point's
//! status is part of the worker protocol, so it is defined there; a sweep's is the server's own.

use serde::Serialize;
pub use yieldsweep_protocol::PointStatus;

/// Where a sweep is, from its points: `running` once any point was leased or finished.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, utoipa::ToSchema)]
#[serde(rename_all = "lowercase")]
pub enum SweepStatus {
    Queued,
    Running,
    /// Every point reached a final status.
    Done,
    Cancelled,
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The names the database, the API and the dashboard use: serde's, sqlx's and `as_str`
    /// agree, and the schema's CHECK constraint allows exactly them.
    #[test]
    fn every_status_has_one_name() {
        let schema = include_str!("../../../migrations/0001_sweeps_and_points.sql");
        let check = schema.lines().find(|l| l.contains("CHECK (status IN")).expect("the status constraint");
        let allowed: Vec<&str> = check.split('\'').skip(1).step_by(2).collect();
        let names: Vec<&str> = PointStatus::ALL.iter().map(|s| s.as_str()).collect();
        assert_eq!(allowed, names);
        for s in PointStatus::ALL {
            assert_eq!(serde_json::to_value(s).unwrap(), serde_json::json!(s.as_str()));
            assert_eq!(s.to_string(), s.as_str());
        }
        assert_eq!(serde_json::to_value(SweepStatus::Running).unwrap(), serde_json::json!("running"));
    }

    #[tokio::test]
    async fn the_database_reads_and_writes_the_same_names() {
        let pool = sqlx::SqlitePool::connect("sqlite::memory:").await.unwrap();
        for s in PointStatus::ALL {
            let (text, back): (String, PointStatus) =
                sqlx::query_as("SELECT ?1, ?1").bind(s).fetch_one(&pool).await.unwrap();
            assert_eq!((text.as_str(), back), (s.as_str(), s));
        }
    }
}
