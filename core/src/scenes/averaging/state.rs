//! An averager's state in a [`snapshot`](crate::snapshot) payload, and back: its tracks, where
//! its window began, how far its search got, the last check's decision, whether the budget
//! stopped it, the age of the replicas when it began (a chained point's), and a periodic run's
//! cycles. The protocol, drive and time step are the point's, given again on restore.

use super::{Averager, Decision, Drift};
use crate::observable::Observable;
use crate::scenes::runner::{Dynamics, Sample, Sink};
use crate::snapshot::{Reader, SnapshotError, Writer};
use crate::stats::cycles::Cycles;
use crate::stats::track::Track;

fn observable_code(o: Observable) -> u32 {
    o.index() as u32
}

fn save_tracks(w: &mut Writer, tracks: &[Track]) {
    w.u64(tracks.len() as u64);
    for t in tracks {
        t.save_state(w);
    }
}

fn restore_tracks(r: &mut Reader<'_>, replicas: usize) -> Result<Vec<Track>, SnapshotError> {
    let n = r.u64()?;
    if n != replicas as u64 {
        return Err(SnapshotError::Mismatch(format!("tracks of {n} replicas, not {replicas}")));
    }
    (0..n).map(|_| Track::restore_state(r)).collect()
}

impl<M: Dynamics> Sink<M> for Averager {
    #[inline]
    fn push(&mut self, r: usize, m: &M, s: Sample) {
        Averager::push(self, r, m, s);
    }
    fn save(&self, w: &mut Writer) {
        self.save_state(w);
    }
}

impl Averager {
    /// Appends the state to `w`.
    pub fn save_state(&self, w: &mut Writer) {
        save_tracks(w, &self.run);
        match &self.window {
            Some(tracks) => {
                w.u32(1);
                save_tracks(w, tracks);
            }
            None => w.u32(0),
        }
        w.u64(self.window_start);
        w.u64(self.search_length);
        match &self.decision {
            Some(d) => {
                w.u32(1);
                w.u64(d.start as u64);
                w.u32(u32::from(d.ended));
                w.u64(d.drifting.len() as u64);
                for (o, drift) in &d.drifting {
                    w.u32(observable_code(*o));
                    w.f64(drift.change);
                    w.f64(drift.error);
                }
                w.u32(u32::from(d.too_drifting));
                w.u32(match d.targets_met {
                    None => 0,
                    Some(false) => 1,
                    Some(true) => 2,
                });
            }
            None => w.u32(0),
        }
        w.u32(u32::from(self.stopped_by_budget));
        w.f64(self.age);
        match &self.cycles {
            Some(c) => {
                w.u32(1);
                c.save_state(w);
            }
            None => w.u32(0),
        }
    }

    /// Replaces the state by the one [`Averager::save_state`] wrote (for an averager of the
    /// same point).
    pub fn restore_state(&mut self, r: &mut Reader<'_>) -> Result<(), SnapshotError> {
        let replicas = self.run.len();
        self.run = restore_tracks(r, replicas)?;
        self.window = match r.u32()? {
            0 => None,
            _ => Some(restore_tracks(r, replicas)?),
        };
        self.window_start = r.u64()?;
        self.search_length = r.u64()?;
        self.decision = match r.u32()? {
            0 => None,
            _ => {
                let start = usize::try_from(r.u64()?).map_err(|_| SnapshotError::Mismatch("a start block".into()))?;
                let ended = r.u32()? != 0;
                let n = r.u64()?;
                let mut drifting = Vec::new();
                for _ in 0..n.min(Observable::ALL.len() as u64) {
                    let code = r.u32()? as usize;
                    let o = *Observable::ALL
                        .get(code)
                        .ok_or_else(|| SnapshotError::Mismatch(format!("observable {code}")))?;
                    drifting.push((o, Drift { change: r.f64()?, error: r.f64()? }));
                }
                let too_drifting = r.u32()? != 0;
                let targets_met = match r.u32()? {
                    0 => None,
                    1 => Some(false),
                    _ => Some(true),
                };
                Some(Decision { start, ended, drifting, too_drifting, targets_met })
            }
        };
        self.stopped_by_budget = r.u32()? != 0;
        self.age = r.f64()?;
        self.cycles = match (r.u32()?, self.cycles.is_some()) {
            (0, false) => None,
            (1, true) => Some(Cycles::restore_state(r)?),
            _ => return Err(SnapshotError::Mismatch("an averager of another kind (periodic or noisy)".into())),
        };
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::Drive;
    use crate::spec::{Protocol, Span};

    fn protocol() -> Protocol {
        Protocol {
            transient: None,
            window: None,
            first_run: Span::Strain(1.0),
            budget: Span::Strain(4.0),
            targets: Vec::new(),
            replicas: 2,
        }
    }

    #[test]
    fn a_restored_averager_finishes_as_the_original() {
        let (p, drive, dt) = (protocol(), Drive::Strain { gd: 0.1 }, 0.01);
        let mut avg = Averager::new(&p, drive, dt, 2);
        let sample = |i: u64, r: usize| ([1.0 + 0.1 * ((i * 7 + r as u64) % 13) as f64, 0.1, 0.01, 0.0], i % 2);
        for i in 0..3000 {
            for r in 0..2 {
                let (v, j) = sample(i, r);
                avg.run[r].push(v, j, || 0.5);
            }
        }
        avg.decision = Some(avg.decide(true));
        avg.open_window();
        for i in 0..500 {
            for r in 0..2 {
                let (v, j) = sample(i, r);
                avg.run[r].push(v, j, || 0.5);
                avg.window.as_mut().unwrap()[r].push(v, j, || 0.5);
            }
        }
        let mut w = Writer::new();
        avg.save_state(&mut w);
        let payload = w.into_payload();
        let mut r = Reader::new(&payload);
        let mut back = Averager::new(&p, drive, dt, 2);
        back.restore_state(&mut r).unwrap();
        r.finish().unwrap();
        assert_eq!(back.decision, avg.decision);
        assert_eq!(back.finish(16, true), avg.finish(16, true));
        let mut three = Averager::new(&p, drive, dt, 3);
        assert!(matches!(three.restore_state(&mut Reader::new(&payload)), Err(SnapshotError::Mismatch(_))));
    }
}
