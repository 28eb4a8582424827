//! A lattice's state in a [`snapshot`](crate::snapshot) payload, and back.
//!
//! Between steps a lattice is its drive (scenes change it), its strains, its basins (centres and half-widths; the
//! reciprocals are recomputed, bit for bit the same division), the jumps per site, time, step
//! and jump counts, the means, and its generator's position. The rates and the projection's
//! buffers are scratch that every step writes before it reads, so they are not saved.

use super::Lattice;
use crate::real::Real;
use crate::snapshot::{Reader, SnapshotError, Writer};

impl<R: Real> Lattice<R> {
    /// Appends the state to `w`.
    pub fn save_state(&self, w: &mut Writer) {
        w.u64(self.params.size.get() as u64);
        w.drive(self.params.drive);
        for field in &self.e {
            w.f64s(field);
        }
        for basins in [&self.basins2, &self.basins3] {
            w.f64s(&basins.e0);
            w.f64s(basins.d());
        }
        w.u32s(&self.activity);
        w.f64(self.t);
        w.u64(self.steps);
        w.u64(self.jumps);
        for m in self.means {
            w.f64(m);
        }
        w.rng(&self.rng);
    }

    /// Replaces the state by the one `r` holds, saved from a lattice of the same size by
    /// [`Lattice::save_state`]; the parameters other than the drive stay this lattice's own.
    pub fn restore_state(&mut self, r: &mut Reader<'_>) -> Result<(), SnapshotError> {
        let l = r.u64()?;
        if l != self.params.size.get() as u64 {
            return Err(SnapshotError::Mismatch(format!("a lattice of L = {l}, not {}", self.params.size.get())));
        }
        self.set_drive(r.drive()?);
        for (field, name) in self.e.iter_mut().zip(["e1", "e2", "e3"]) {
            r.f64s_into(field, name)?;
        }
        for (basins, name) in [(&mut self.basins2, "e2's basins"), (&mut self.basins3, "e3's basins")] {
            r.f64s_into(&mut basins.e0, name)?;
            let d = r.f64s()?;
            basins.set_half_widths_from(&d).map_err(|n| SnapshotError::Mismatch(format!("{name}: {n} half-widths")))?;
        }
        let activity = r.u32s()?;
        if activity.len() != self.activity.len() {
            return Err(SnapshotError::Mismatch(format!("{} activity counts", activity.len())));
        }
        self.activity = activity;
        self.t = r.f64()?;
        self.steps = r.u64()?;
        self.jumps = r.u64()?;
        for m in &mut self.means {
            *m = r.f64()?;
        }
        self.rng = r.rng()?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use crate::integrator::Integrator;
    use crate::lattice::{Lattice, LatticeParams};
    use crate::params::{Drive, Material, SystemSize};
    use crate::snapshot::{open, seal, Reader, SnapshotError, Writer};

    fn params(l: i64) -> LatticeParams {
        let m = Material::new(0.3, 4.0, 0.0).unwrap();
        LatticeParams::new(SystemSize::new(l).unwrap(), m, Drive::strain(0.1).unwrap(), 0.01, Integrator::Euler)
            .unwrap()
    }

    fn same_bits(a: &Lattice, b: &Lattice) -> bool {
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        (0..3).all(|c| bits(&a.e[c]) == bits(&b.e[c]))
            && bits(&a.basins2.e0) == bits(&b.basins2.e0)
            && bits(a.basins3.d()) == bits(b.basins3.d())
            && a.activity == b.activity
            && (a.t.to_bits(), a.steps, a.jumps) == (b.t.to_bits(), b.steps, b.jumps)
    }

    #[test]
    fn a_restored_lattice_goes_on_with_the_same_bits() {
        let mut run = Lattice::<f64>::new(params(16), 5);
        for _ in 0..3000 {
            run.step().unwrap();
        }
        assert!(run.jumps > 0, "the test needs basin jumps (generator draws) before the snapshot");
        let mut w = Writer::new();
        run.save_state(&mut w);
        let bytes = seal("test point", &w.into_payload());
        // A fresh lattice of another seed, given the saved state.
        let mut resumed = Lattice::<f64>::new(params(16), 99);
        let mut r = Reader::new(open(&bytes, "test point").unwrap());
        resumed.restore_state(&mut r).unwrap();
        r.finish().unwrap();
        assert!(same_bits(&run, &resumed));
        for _ in 0..3000 {
            let (a, b) = (run.step().unwrap(), resumed.step().unwrap());
            assert_eq!((a.stress.to_bits(), a.jumps), (b.stress.to_bits(), b.jumps));
        }
        assert!(run.jumps > 0 && same_bits(&run, &resumed));
    }

    #[test]
    fn a_state_of_another_size_is_refused() {
        let mut w = Writer::new();
        Lattice::<f64>::new(params(16), 1).save_state(&mut w);
        let payload = w.into_payload();
        let e = Lattice::<f64>::new(params(8), 1).restore_state(&mut Reader::new(&payload)).unwrap_err();
        assert!(matches!(e, SnapshotError::Mismatch(_)) && e.to_string().contains("L = 16"), "{e}");
    }
}
