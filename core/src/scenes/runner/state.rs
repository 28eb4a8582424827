//! A runner's state in a [`snapshot`](crate::snapshot) payload, and back: its counts, the series
//! rows kept and those still being summed or waiting for the other replicas. The models are
//! saved by their owners ([`crate::lattice::Lattice::save_state`]); the observer is the caller's.

use super::Runner;
use crate::observe::SeriesRow;
use crate::snapshot::{Reader, SnapshotError, Writer};

fn save_row(w: &mut Writer, row: &SeriesRow) {
    for x in [row.t, row.strain, row.stress, row.e1, row.e3, row.energy] {
        w.f64(x);
    }
    w.u64(row.plastic_events);
}

fn restore_row(r: &mut Reader<'_>) -> Result<SeriesRow, SnapshotError> {
    Ok(SeriesRow {
        t: r.f64()?,
        strain: r.f64()?,
        stress: r.f64()?,
        e1: r.f64()?,
        e3: r.f64()?,
        energy: r.f64()?,
        plastic_events: r.u64()?,
    })
}

fn save_rows<'r>(w: &mut Writer, rows: impl ExactSizeIterator<Item = &'r SeriesRow>) {
    w.u64(rows.len() as u64);
    for row in rows {
        save_row(w, row);
    }
}

fn restore_rows(r: &mut Reader<'_>) -> Result<Vec<SeriesRow>, SnapshotError> {
    let n = r.u64()?;
    // Not allocated up front: a damaged count fails at the first row missing.
    (0..n).map(|_| restore_row(r)).collect()
}

impl<M> Runner<'_, M> {
    /// Appends the runner's state (not its models') to `w`.
    pub fn save_state(&self, w: &mut Writer) {
        w.u64(self.models.len() as u64);
        for x in [self.planned, self.steps, self.done, self.every_report, self.every_row] {
            w.u64(x);
        }
        w.u32(self.series_points);
        for (stress, steps, jumps) in &self.partial {
            w.f64(*stress);
            w.u64(*steps);
            w.u64(*jumps);
        }
        for queue in &self.pending {
            save_rows(w, queue.iter());
        }
        save_rows(w, self.rows.iter());
        w.u32(u32::from(self.recording));
        w.f64(self.strain_origin);
    }

    /// Replaces the runner's state (not its models') by the one [`Runner::save_state`] wrote.
    pub fn restore_state(&mut self, r: &mut Reader<'_>) -> Result<(), SnapshotError> {
        let n = r.u64()?;
        if n != self.models.len() as u64 {
            return Err(SnapshotError::Mismatch(format!("a runner of {n} replicas, not {}", self.models.len())));
        }
        self.planned = r.u64()?;
        self.steps = r.u64()?;
        self.done = r.u64()?;
        self.every_report = r.u64()?;
        self.every_row = r.u64()?;
        self.series_points = r.u32()?;
        for p in &mut self.partial {
            *p = (r.f64()?, r.u64()?, r.u64()?);
        }
        for queue in &mut self.pending {
            *queue = restore_rows(r)?.into();
        }
        // A snapshot is taken between chunks, where the observer has been handed every row all
        // replicas had closed (or where no row is pending).
        self.forwarded = self.pending.iter().map(|q| q.len()).min().unwrap_or(0);
        self.rows = restore_rows(r)?;
        self.recording = r.u32()? != 0;
        self.strain_origin = r.f64()?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use crate::integrator::Integrator;
    use crate::lattice::{Lattice, LatticeParams};
    use crate::observe::Observer;
    use crate::params::{Drive, Material, SystemSize};
    use crate::scenes::runner::Runner;
    use crate::snapshot::{Reader, Writer};

    struct Quiet;
    impl Observer for Quiet {}

    fn lattices(seed: u64) -> Vec<Lattice> {
        let m = Material::new(0.2, 4.0, 0.0).unwrap();
        let p =
            LatticeParams::new(SystemSize::new(8).unwrap(), m, Drive::strain(0.1).unwrap(), 0.01, Integrator::Euler)
                .unwrap();
        Lattice::replicas(p, seed, crate::lattice::Parallelism::Serial, 2)
    }

    #[test]
    fn a_restored_runner_records_the_same_series() {
        let (mut quiet, mut quiet2) = (Quiet, Quiet);
        let mut a = Runner::new(lattices(3), &mut quiet, 5000, 5000, 64);
        a.run("first", 1234, |_, _, _| {}).unwrap();
        let mut w = Writer::new();
        a.save_state(&mut w);
        for m in &a.models {
            m.save_state(&mut w);
        }
        let payload = w.into_payload();
        let mut b = Runner::new(lattices(9), &mut quiet2, 1, 1, 1);
        let mut r = Reader::new(&payload);
        b.restore_state(&mut r).unwrap();
        for m in &mut b.models {
            m.restore_state(&mut r).unwrap();
        }
        r.finish().unwrap();
        for runner in [&mut a, &mut b] {
            runner.run("second", 3000, |_, _, _| {}).unwrap();
            runner.flush_row();
        }
        let bits =
            |rows: &[crate::observe::SeriesRow]| rows.iter().map(|x| x.values().map(f64::to_bits)).collect::<Vec<_>>();
        assert!(a.rows.len() > 30);
        assert_eq!(bits(&a.rows), bits(&b.rows));
        assert_eq!(a.steps(), b.steps());
    }
}
