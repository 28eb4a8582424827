//! The averages of a deterministic one-site run (smooth or cuspy potential): its steady state is
//! a stick-slip cycle, averaged over whole periods after it settles ([`crate::stats::cycles`]),
//! instead of a noisy series judged by the noise estimators.
//!
//! The averaged periods are those that start at or after the averaged part opened (after the
//! given transient) and from which successive periods agree. A cycle still settling when the
//! window opened is averaged from where it settled, and says so; one that has not settled by
//! the end of the run, or that leaves fewer than two settled periods, has not converged.

use super::{Averager, Averages};
use crate::observable::Observable;
use crate::outcome::{Convergence, Scalar};
use crate::params::Drive;
use crate::stats::cycles::{Cycles, Periodic};

impl Averager {
    /// [`Averager::finish`] for a periodic run: the means over whole settled periods.
    pub(super) fn finish_periodic(&self, cycles: &Cycles) -> Averages {
        let per_step = self.unit_per_step();
        let unit = self.unit();
        let at = |steps: u64| steps as f64 * per_step;
        let opened = if self.window.is_some() { self.window_start } else { 0 };
        let total = self.run[0].steps();
        let budget = at(total);
        let measured = self.measured();
        let mut warnings = Vec::new();
        let mut scalars = Vec::new();
        let analyses: Vec<(Observable, Option<Periodic>)> = [measured, Observable::E1, Observable::Energy]
            .into_iter()
            .map(|o| (o, cycles.analyse(o.index(), opened)))
            .collect();
        let Some(cycle) = analyses[0].1 else {
            // No two slips in the window: an arrested element (stress control below the yield
            // stress) or a window shorter than a period. The series then settles to a fixed
            // point, or the window cannot tell: the noise estimators judge it.
            let mut averages = self.finish_noisy(1, false);
            if at(total - opened) > 0.0 && self.run[0].jumps_from(0) > 0 {
                averages.warnings.push(format!(
                    "the averaged part ({unit} {:.4} to {:.4}) holds fewer than two slips of the stick-slip cycle: not a whole period; raise window_{unit}",
                    at(opened),
                    at(total)
                ));
                averages.convergence.converged = false;
            }
            return averages;
        };
        // Every observable is averaged over whole periods from where the measured one settled
        // (or, if it settles later, from where it does).
        let from = cycle.from;
        for (o, _) in &analyses {
            let name = o.name();
            let Some(p) = cycles.analyse(o.index(), from) else { continue };
            scalars.push(Scalar {
                name: name.into(),
                value: p.mean,
                error: Some(p.error),
                tau: Some(at(p.period_steps.round() as u64)),
                n_eff: Some(p.periods as f64),
                systematic: None,
            });
        }
        for (o, p) in &analyses {
            if let Some(p) = p.filter(|p| p.periods > 1) {
                scalars.push(Scalar::new(&format!("{}_drift", o.name()), p.last_change, Some(p.error)));
            }
        }
        let span = cycle.to - from;
        let strain_done = match self.drive {
            Drive::Strain { gd } => span as f64 * gd * self.dt,
            Drive::Stress { .. } => scalars[0].value * span as f64 * self.dt,
        };
        // One slip ends each period.
        let slips_per_period = 1.0;
        let rate = if strain_done.abs() > 0.0 { slips_per_period * cycle.periods as f64 / strain_done } else { 0.0 };
        scalars.push(Scalar::new("plastic_rate", rate, None));
        scalars.push(Scalar::new("window_strain_done", strain_done, None));
        scalars.push(Scalar::new("period", at(cycle.period_steps.round() as u64), None));

        let settled = analyses.iter().all(|(_, p)| p.is_none_or(|p| p.settled));
        if cycles.first_slip(opened).is_some_and(|first| first < from) {
            warnings.push(format!(
                "the stick-slip cycle settled at {unit} {:.4}, after the averaged part opened at {:.4}: averaged over the {} whole periods from there to {:.4}; lengthen the transient",
                at(from),
                at(opened),
                cycle.periods,
                at(cycle.to)
            ));
        }
        if !settled {
            let moving: Vec<String> = analyses
                .iter()
                .filter_map(|(o, p)| {
                    p.filter(|p| !p.settled).map(|p| format!("{} by {:+.3e}", o.name(), p.last_change))
                })
                .collect();
            warnings.push(format!(
                "not converged: the stick-slip cycle has not settled by {unit} {:.4}: its last two periods differ ({}); raise window_{unit}",
                at(total),
                moving.join(", ")
            ));
        }
        let convergence = Convergence {
            converged: settled,
            unit: unit.into(),
            equilibration: at(from),
            run: at(total),
            budget,
            replicas: 1,
            window: [at(from), at(cycle.to)],
            target_met: None,
            stopped: "fixed".into(),
            stop_chance: 0.0,
        };
        let measured = scalars[0].clone();
        Averages { scalars, convergence, warnings, measured }
    }
}

#[cfg(test)]
mod tests {
    use crate::observe::Silent;
    use crate::outcome::Outcome;
    use crate::potential::PotentialKind;
    use crate::run::run_point;
    use crate::spec::{ModelKind, PointSpec};

    fn one_site(alpha: f64, gd: f64, spans: Option<(f64, f64)>, seed: u64) -> Outcome {
        let spec = PointSpec {
            model: Some(ModelKind::OneSite),
            alpha: Some(alpha),
            gd: Some(gd),
            transient_strain: spans.map(|s| s.0),
            window_strain: spans.map(|s| s.1),
            seed: Some(seed),
            ..Default::default()
        };
        run_point(&spec, &mut Silent).unwrap()
    }

    /// The README's first sweep had 10 of 18 points `converged: no` with errors of 4-15 % from
    /// the noise estimators: whole periods give the long run's mean within errors below 0.1 %.
    #[test]
    fn a_short_window_of_whole_periods_agrees_with_a_run_twenty_times_longer() {
        let short = one_site(0.25, 0.1, Some((5.0, 20.0)), 1);
        let long = one_site(0.25, 0.1, None, 1);
        assert!(long.convergence.as_ref().unwrap().window[1] > 400.0, "the default window is long");
        for o in [&short, &long] {
            assert!(o.convergence.as_ref().unwrap().converged, "{:?}", o.warnings);
        }
        for name in ["sigma", "e1"] {
            let (a, b) = (short.scalar(name).unwrap(), long.scalar(name).unwrap());
            let (ea, eb) = (a.error.unwrap(), b.error.unwrap());
            assert!(ea < 1e-3 * a.value.abs(), "{name}: {} ± {ea}", a.value);
            assert!(
                (a.value - b.value).abs() <= 3.0 * ea.hypot(eb),
                "{name}: {} ± {ea} against {} ± {eb}",
                a.value,
                b.value
            );
        }
        // One slip into the next basin of 1 - cos e2 each 2 pi of strain.
        let rate = long.scalar("plastic_rate").unwrap().value;
        assert!((rate - 0.5 / std::f64::consts::PI).abs() < 1e-3, "plastic rate {rate}");
        assert!(long.series.iter().any(|r| r.plastic_events > 0), "the series counts the slips");
    }

    #[test]
    fn a_cycle_still_settling_at_the_end_of_its_window_has_not_converged() {
        // At gd = 1 the first slip comes at strain 16 and the period is still shrinking at 25.
        let o = one_site(0.25, 1.0, Some((5.0, 20.0)), 1);
        assert!(!o.convergence.as_ref().unwrap().converged);
        assert!(o.warnings.iter().any(|w| w.contains("has not settled")), "{:?}", o.warnings);
    }

    #[test]
    fn seeds_of_a_deterministic_point_give_the_same_bits() {
        let (a, b) = (one_site(0.5, 0.1, Some((5.0, 20.0)), 1), one_site(0.5, 0.1, Some((5.0, 20.0)), 2));
        assert_eq!(a.scalars, b.scalars);
        assert!(PotentialKind::Smooth.deterministic() && !PotentialKind::Stochastic.deterministic());
    }
}
