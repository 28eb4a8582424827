//! A one-site model's state in a [`snapshot`](crate::snapshot) payload, and back: its strains,
//! time, basin (centre, reciprocal half-width and reach), jump count and generator position. The
//! lane is the parameters', rebuilt by [`OneSite::new`].

use super::OneSite;
use crate::snapshot::{Reader, SnapshotError, Writer};

impl OneSite {
    /// Appends the state to `w`.
    pub fn save_state(&self, w: &mut Writer) {
        let s = &self.state;
        for x in [s.e1, s.e2, s.t, s.e0, s.inv_d, s.reach] {
            w.f64(x);
        }
        w.u64(self.jumps);
        w.rng(&self.rng);
    }

    /// Replaces the state by the one [`OneSite::save_state`] wrote.
    pub fn restore_state(&mut self, r: &mut Reader<'_>) -> Result<(), SnapshotError> {
        let s = &mut self.state;
        for x in [&mut s.e1, &mut s.e2, &mut s.t, &mut s.e0, &mut s.inv_d, &mut s.reach] {
            *x = r.f64()?;
        }
        self.jumps = r.u64()?;
        self.rng = r.rng()?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use crate::integrator::Integrator;
    use crate::one_site::{OneSite, OneSiteParams};
    use crate::params::{Drive, Material};
    use crate::potential::PotentialKind;
    use crate::snapshot::{Reader, Writer};

    #[test]
    fn a_restored_site_goes_on_with_the_same_bits() {
        let m = Material::new(0.3, 1.0, 0.0).unwrap();
        let p =
            OneSiteParams::new(m, PotentialKind::Stochastic, Drive::strain(0.1).unwrap(), 1.0, 0.01, Integrator::Heun)
                .unwrap();
        let mut a = OneSite::new(p, 5);
        for _ in 0..200_000 {
            a.step();
        }
        let mut w = Writer::new();
        a.save_state(&mut w);
        let payload = w.into_payload();
        let mut b = OneSite::new(p, 99);
        let mut r = Reader::new(&payload);
        b.restore_state(&mut r).unwrap();
        r.finish().unwrap();
        assert!(a.jumps > 10, "the run crossed basins: {}", a.jumps);
        for _ in 0..50_000 {
            let (x, y) = (a.step(), b.step());
            assert_eq!(x.stress.to_bits(), y.stress.to_bits());
        }
        assert_eq!((a.jumps, a.e1().to_bits(), a.e2().to_bits()), (b.jumps, b.e1().to_bits(), b.e2().to_bits()));
    }
}
