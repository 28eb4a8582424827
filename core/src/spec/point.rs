//! A validated point: what it runs ([`PointRun`]), the [`Protocol`] of its phases, and what it
//! costs in site-steps.

use crate::lattice::LatticeParams;
use crate::one_site::OneSiteParams;
use crate::params::{Drive, Material};
use crate::real::Precision;
use crate::spec::kinds::{MapKind, SceneKind};
use crate::spec::target::Target;

/// How long a phase lasts: a strain (strain control) or a time (stress control).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Span {
    Strain(f64),
    Time(f64),
}

/// How a lattice run reaches its steady state and how long it measures it; a one-site run's
/// transient and window are always fixed.
#[derive(Debug, Clone, PartialEq)]
pub struct Protocol {
    /// Discarded start: fixed, or `None` for the end of the transient detected from the series.
    pub transient: Option<Span>,
    /// Measured part: fixed (for slip_orientation each of the consecutive windows, for
    /// non_uniform_yielding and steady-state maps the maps' window), or `None` to average
    /// until the targets are met.
    pub window: Option<Span>,
    /// The first run of a replica (from the start, the given transient included): a run that
    /// has not reached its steady state (or its targets) doubles, up to the budget.
    pub first_run: Span,
    /// The most a replica runs looking for the steady state and, without a fixed window,
    /// averaging it.
    pub budget: Span,
    pub targets: Vec<Target>,
    pub replicas: u32,
}

impl Protocol {
    /// A protocol of fixed spans, one replica, no targets (the one-site model's).
    pub fn fixed(transient: Span, window: Span) -> Self {
        let budget = match (transient, window) {
            (Span::Strain(a), Span::Strain(b)) => Span::Strain(a + b),
            (Span::Time(a), Span::Time(b)) => Span::Time(a + b),
            _ => window,
        };
        Self {
            transient: Some(transient),
            window: Some(window),
            first_run: budget,
            budget,
            targets: Vec::new(),
            replicas: 1,
        }
    }
}

/// The annealed-sample protocol (Fig. 8-10).
#[derive(Debug, Clone, PartialEq)]
pub struct AnnealProtocol {
    /// Strain of the steady state prepared at the loading rate: fixed, or `None` to run until
    /// the steady state is detected (runs of `min_strain`, doubled up to `max_strain`).
    pub prep: Protocol,
    /// Time of annealing at gd = 0 with `de0/dt = D lap e0`.
    pub anneal_time: f64,
    pub diffusion: f64,
    /// Set e0 to its mean after diffusing (the paper's long-annealing limit).
    pub uniform: bool,
    pub load_strain: f64,
    /// Width of the map windows A, B, C.
    pub map_window: f64,
}

/// What a validated point runs.
#[derive(Debug, Clone, PartialEq)]
pub enum PointRun {
    OneSite {
        params: OneSiteParams,
        protocol: Protocol,
    },
    /// `local_friction` by quasi-static yielding: no dynamics, only the material.
    LocalYield {
        material: Material,
    },
    Lattice {
        params: LatticeParams,
        protocol: Protocol,
        maps: Vec<MapKind>,
    },
    Slip {
        params: LatticeParams,
        protocol: Protocol,
        windows: u32,
    },
    Annealed {
        params: LatticeParams,
        protocol: AnnealProtocol,
    },
}

/// A validated point.
#[derive(Debug, Clone, PartialEq)]
pub struct Point {
    pub scene: SceneKind,
    pub seed: u64,
    /// Rows of the decimated time series over the whole run (0 for none).
    pub series_points: u32,
    pub run: PointRun,
}

impl Point {
    /// Site-steps (sites x steps x force evaluations x replicas) the point may take: its cost
    /// at most, with a search for the steady state that runs to its budget.
    pub fn site_steps(&self) -> f64 {
        self.cost(|p| p.budget)
    }

    /// Site-steps the point takes at least: a search that ends after its first run.
    pub fn least_site_steps(&self) -> f64 {
        self.cost(|p| p.first_run)
    }

    /// Site-steps of one step of the point (sites x force evaluations x replicas; 0 for the
    /// quasi-static local friction): a finished point took its outcome's `steps` times this.
    pub fn site_steps_per_step(&self) -> f64 {
        let lattice = |params: &LatticeParams, replicas: u32| {
            (params.size.sites() as u64 * params.integrator.stages()) as f64 * f64::from(replicas)
        };
        match &self.run {
            PointRun::LocalYield { .. } => 0.0,
            PointRun::OneSite { params, .. } => params.integrator.stages() as f64,
            PointRun::Lattice { params, protocol, .. } | PointRun::Slip { params, protocol, .. } => {
                lattice(params, protocol.replicas)
            }
            PointRun::Annealed { params, .. } => lattice(params, 1),
        }
    }

    /// The precision a lattice point computes in; `None` for the one-site model and local friction.
    pub fn lattice_precision(&self) -> Option<Precision> {
        match &self.run {
            PointRun::OneSite { .. } | PointRun::LocalYield { .. } => None,
            PointRun::Lattice { params, .. } | PointRun::Slip { params, .. } | PointRun::Annealed { params, .. } => {
                Some(params.precision)
            }
        }
    }

    /// The cost when a search runs for `searched(protocol)`.
    fn cost(&self, searched: impl Fn(&Protocol) -> Span) -> f64 {
        let time = |sp: Span, drive: Drive| match (sp, drive) {
            (Span::Strain(x), Drive::Strain { gd }) => x / gd,
            (Span::Time(x), _) | (Span::Strain(x), Drive::Stress { .. }) => x,
        };
        // What a protocol runs: its fixed spans, and its search where it has one.
        let length = |p: &Protocol, drive: Drive, windows: f64| {
            let fixed = |sp: Option<Span>| sp.map_or(0.0, |sp| time(sp, drive));
            let search = time(searched(p), drive);
            match (p.transient, p.window) {
                (Some(_), Some(_)) => fixed(p.transient) + windows * fixed(p.window),
                (None, Some(_)) => search + windows * fixed(p.window),
                (_, None) => search.max(fixed(p.transient)),
            }
        };
        let (params, total_time, replicas) = match &self.run {
            PointRun::LocalYield { .. } => return 0.0,
            PointRun::OneSite { params, protocol } => {
                let stages = params.integrator.stages() as f64;
                return length(protocol, params.drive, 1.0) / params.dt.get() * stages;
            }
            PointRun::Lattice { params, protocol, .. } => {
                (params, length(protocol, params.drive, 1.0), protocol.replicas)
            }
            PointRun::Slip { params, protocol, windows } => {
                (params, length(protocol, params.drive, f64::from(*windows)), protocol.replicas)
            }
            PointRun::Annealed { params, protocol } => {
                let prep = length(&protocol.prep, params.drive, 0.0);
                let load = time(Span::Strain(protocol.load_strain), params.drive);
                (params, prep + protocol.anneal_time + load, 1)
            }
        };
        total_time / params.dt.get()
            * params.size.sites() as f64
            * params.integrator.stages() as f64
            * f64::from(replicas)
    }
}
