//! The store: the one module that writes the tables. Every change of a point's status is a named
//! function of [`points`] (`lease`, `finish`, `fail`, `release`, `expire`, `requeue`, `cancel`,
//! ...), one SQL statement or one transaction, guarded by the statuses its [`Transition`] leaves
//! from: a call on a point in any other status changes nothing. The legal transitions are the
//! table [`Transition::from`] / [`Transition::to`], written once here and tested below.
//!
//! Handlers call the store and never write SQL that changes a status themselves; what a status
//! change announces (events, sweeps finished) is the caller's, after the store's transaction.

pub mod files;
pub mod points;
pub mod removal;
pub mod rounds;
pub mod snapshots;
pub mod status;
pub mod sweeps;
pub mod tags;

use status::PointStatus;

/// A change of a point's status: the point lifecycle (queued → leased → done, failed or
/// cancelled, and back to queued when asked for again).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Transition {
    /// A worker takes a queued point.
    Lease,
    /// Its result is stored.
    Finish,
    /// Its result came without the end state the next point of its chain needs: it runs again
    /// (an attempt spent), or fails once it has had its attempts.
    Redo,
    /// Its worker reported a failure: queued again while attempts are left and the worker asks
    /// for a retry, else failed.
    Fail,
    /// Its worker gave it back (told to stop): queued, no attempt spent.
    Release,
    /// Its lease expired: queued again, or failed once it has had its attempts.
    Expire,
    /// A failed or cancelled point asked for again: a fresh start.
    Requeue,
    /// A done point run again to hand on its end state to a chain that now waits for it.
    Rerun,
    /// Its sweep was cancelled or deleted.
    Cancel,
    /// The point its chain starts from failed: it can never start.
    BreakChain,
}

impl Transition {
    pub const ALL: [Transition; 10] = [
        Transition::Lease,
        Transition::Finish,
        Transition::Redo,
        Transition::Fail,
        Transition::Release,
        Transition::Expire,
        Transition::Requeue,
        Transition::Rerun,
        Transition::Cancel,
        Transition::BreakChain,
    ];

    /// The statuses the transition leaves from.
    pub const fn from(self) -> &'static [PointStatus] {
        use PointStatus::*;
        match self {
            Transition::Lease | Transition::BreakChain => &[Queued],
            Transition::Finish | Transition::Fail | Transition::Release | Transition::Expire => &[Leased],
            Transition::Redo | Transition::Rerun => &[Done],
            Transition::Requeue => &[Failed, Cancelled],
            Transition::Cancel => &[Queued, Leased],
        }
    }

    /// The statuses it may end in.
    pub const fn to(self) -> &'static [PointStatus] {
        use PointStatus::*;
        match self {
            Transition::Lease => &[Leased],
            Transition::Finish => &[Done],
            Transition::Redo | Transition::Fail | Transition::Expire => &[Queued, Failed],
            Transition::Release | Transition::Requeue | Transition::Rerun => &[Queued],
            Transition::Cancel => &[Cancelled],
            Transition::BreakChain => &[Failed],
        }
    }

    /// [`Transition::from`] as a JSON array, for `status IN (SELECT value FROM json_each(?))`.
    fn leaves_from_json(self) -> String {
        let names: Vec<String> = self.from().iter().map(|s| format!("\"{}\"", s.as_str())).collect();
        format!("[{}]", names.join(","))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use PointStatus::*;

    /// The lifecycle as DESIGN.md draws it: only a lease enters `leased`, only a stored result
    /// enters `done`; a final status is left only when the point is asked for again (a fresh
    /// start, or a rerun for a chain); every transition leaves from a status it cannot end in but
    /// for a requeue (none does) and every status is reachable.
    #[test]
    fn the_legal_transitions_are_the_point_lifecycle() {
        for t in Transition::ALL {
            assert!(!t.from().is_empty() && !t.to().is_empty(), "{t:?}");
            assert!(t.from().iter().all(|s| !t.to().contains(s)), "{t:?} goes nowhere from where it starts");
            if t.to().contains(&Leased) {
                assert_eq!(t, Transition::Lease);
            }
            if t.to().contains(&Done) {
                assert_eq!(t, Transition::Finish);
            }
            if t.from().iter().any(|s| s.is_final()) {
                assert!([Transition::Requeue, Transition::Rerun, Transition::Redo].contains(&t), "{t:?}");
            }
        }
        for s in PointStatus::ALL {
            assert!(Transition::ALL.iter().any(|t| t.to().contains(&s)), "{s} is never reached");
            assert!(Transition::ALL.iter().any(|t| t.from().contains(&s)), "{s} is never left");
        }
        assert_eq!(Transition::Requeue.leaves_from_json(), r#"["failed","cancelled"]"#);
    }
}
