//! The observables a steady state averages, each named once: the name a result, a target and a
//! CSV column use, a label for axes, its unit, and whether a target may name it. The averager,
//! the targets, the figure and (through `/api/schema`) the dashboard read them from here.

use crate::spec::kinds::Control;

/// A time-averaged observable of a steady state.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Observable {
    /// Macroscopic stress: measured under strain control, imposed under stress control.
    Stress,
    /// Rate of the mean shear strain: imposed under strain control, measured under stress control.
    Rate,
    E1,
    E3,
    Energy,
}

/// What is known of an observable by name.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ObservableInfo {
    /// The scalar's name in a result, a target and a CSV column.
    pub name: &'static str,
    /// What an axis or a column header calls it.
    pub label: &'static str,
    pub unit: &'static str,
    /// Whether a point's `target` may name it (where it is measured, not imposed).
    pub takes_target: bool,
}

impl Observable {
    /// Every observable, in the order of the tracks and of their codes in a snapshot (a change
    /// of order is a change of the snapshot format).
    pub const ALL: [Observable; 5] = [Self::Stress, Self::Rate, Self::E1, Self::E3, Self::Energy];

    pub fn info(self) -> ObservableInfo {
        let (name, label, unit, takes_target) = match self {
            Self::Stress => ("sigma", "stress ⟨σ⟩", "stress", true),
            Self::Rate => ("gd", "strain rate ⟨γ̇⟩", "1/time", true),
            Self::E1 => ("e1", "volume ⟨e1⟩", "strain", true),
            Self::E3 => ("e3", "shear ⟨e3⟩", "strain", false),
            Self::Energy => ("energy", "energy ⟨V⟩", "energy per site", true),
        };
        ObservableInfo { name, label, unit, takes_target }
    }

    pub fn name(self) -> &'static str {
        self.info().name
    }

    /// The observable called `name`, if there is one.
    pub fn named(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|o| o.name() == name)
    }

    /// The observable a run under `control` measures (the other of stress and rate is imposed).
    pub fn measured(control: Control) -> Self {
        match control {
            Control::Strain => Self::Stress,
            Control::Stress => Self::Rate,
        }
    }

    /// Whether a target may name it under `control`: not the imposed one of stress and rate.
    pub fn takes_target_under(self, control: Control) -> bool {
        let imposed = match control {
            Control::Strain => Self::Rate,
            Control::Stress => Self::Stress,
        };
        self.info().takes_target && self != imposed
    }

    /// Its index among [`Observable::ALL`] (the declaration order, which `ALL` follows).
    pub(crate) fn index(self) -> usize {
        self as usize
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_distinct_and_found_again() {
        for o in Observable::ALL {
            assert_eq!(Observable::named(o.name()), Some(o));
            assert_eq!(Observable::ALL[o.index()], o);
        }
        assert_eq!(Observable::named("plastic_rate"), None);
    }

    #[test]
    fn a_target_names_a_measured_observable_only() {
        let under = |c| Observable::ALL.into_iter().filter(move |o| o.takes_target_under(c)).map(Observable::name);
        assert_eq!(under(Control::Strain).collect::<Vec<_>>(), ["sigma", "e1", "energy"]);
        assert_eq!(under(Control::Stress).collect::<Vec<_>>(), ["gd", "e1", "energy"]);
    }
}
