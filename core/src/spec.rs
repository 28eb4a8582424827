//! The point specification: what a user writes (flat, every field optional but `model`), its
//! defaults, and its validation into a [`Point`] of typed parameters that cannot be wrong.
//!
//! Fields that do not apply to the chosen model or control mode are refused rather than ignored,
//! so a typo or a misplaced parameter never silently changes what runs.

use crate::integrator::Integrator;
use crate::lattice::LatticeParams;
use crate::one_site::OneSiteParams;
use crate::params::{in_range, limits, Drive, Material, ParamError, SystemSize};
use crate::potential::PotentialKind;

/// Which model a point runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize), serde(rename_all = "snake_case"))]
pub enum ModelKind {
    OneSite,
    Lattice,
}

/// Strain control (rate `gd` imposed) or stress control (`sigma` imposed).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize), serde(rename_all = "snake_case"))]
pub enum Control {
    #[default]
    Strain,
    Stress,
}

/// What a point runs: the protocol and what it reports (MODEL.md §3).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize), serde(rename_all = "snake_case"))]
pub enum SceneKind {
    /// A transient, then an averaging window: means with errors, series, maps on request.
    #[default]
    SteadyState,
}

/// Maps a lattice point can return.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize), serde(rename_all = "snake_case"))]
pub enum MapKind {
    /// `e2(end) - e2(start)` of the averaging window, divided by the nominal strain (1 = nominal).
    AccumulatedE2,
    /// `e1` at the end of the window.
    E1,
    /// Basin jumps per site during the window.
    Activity,
}

impl MapKind {
    pub fn name(self) -> &'static str {
        match self {
            Self::AccumulatedE2 => "accumulated_e2",
            Self::E1 => "e1",
            Self::Activity => "activity",
        }
    }
}

/// A point as a user writes it. `None` means "the default for this model".
#[derive(Debug, Clone, PartialEq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize), serde(deny_unknown_fields))]
pub struct PointSpec {
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub scene: Option<SceneKind>,
    pub model: Option<ModelKind>,
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub seed: Option<u64>,
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub alpha: Option<f64>,
    #[cfg_attr(feature = "serde", serde(rename = "B", skip_serializing_if = "Option::is_none"))]
    pub b: Option<f64>,
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub p: Option<f64>,
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub control: Option<Control>,
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub gd: Option<f64>,
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub sigma: Option<f64>,
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub k: Option<f64>,
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub potential: Option<PotentialKind>,
    #[cfg_attr(feature = "serde", serde(rename = "L", skip_serializing_if = "Option::is_none"))]
    pub l: Option<i64>,
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub dt: Option<f64>,
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub integrator: Option<Integrator>,
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub transient_strain: Option<f64>,
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub window_strain: Option<f64>,
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub transient_time: Option<f64>,
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub window_time: Option<f64>,
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub series_points: Option<u32>,
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub maps: Option<Vec<MapKind>>,
}

/// How long a phase lasts: a strain (strain control) or a time (stress control).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Span {
    Strain(f64),
    Time(f64),
}

/// The measurement protocol of a steady-state point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Protocol {
    /// Discarded start.
    pub transient: Span,
    /// Averaging window.
    pub window: Span,
    /// Rows of the decimated time series over the whole run (0 for none).
    pub series_points: u32,
    pub seed: u64,
}

/// A validated point.
#[derive(Debug, Clone, PartialEq)]
pub enum Point {
    OneSite { params: OneSiteParams, protocol: Protocol },
    Lattice { params: LatticeParams, protocol: Protocol, maps: Vec<MapKind> },
}

/// Most site-steps a point may ask for (a few hours on one core).
pub const MAX_SITE_STEPS: f64 = 2e12;
/// Most series rows a point may ask for.
pub const MAX_SERIES_POINTS: u32 = 100_000;

/// Defaults of MODEL.md §2/§1: lattice `B = 4`, one-site `B = 1`, `k = 0.1`, `dt = 0.01`.
pub mod defaults {
    pub const SEED: u64 = 1;
    pub const GD: f64 = 0.1;
    pub const DT: f64 = 0.01;
    pub const K: f64 = 0.1;
    pub const B_ONE_SITE: f64 = 1.0;
    pub const B_LATTICE: f64 = 4.0;
    pub const L: i64 = 32;
    pub const SERIES_POINTS: u32 = 500;
    /// One-site spans, in periods of the potential.
    pub const ONE_SITE_TRANSIENT_PERIODS: f64 = 5.0;
    pub const ONE_SITE_WINDOW_PERIODS: f64 = 50.0;
    pub const LATTICE_TRANSIENT_STRAIN: f64 = 1.0;
    pub const LATTICE_WINDOW_STRAIN: f64 = 2.0;
    /// Stress-control spans, in time units.
    pub const TRANSIENT_TIME: f64 = 100.0;
    pub const WINDOW_TIME: f64 = 1000.0;
}

fn refuse_field<T>(field: &str, value: &Option<T>, why: &str) -> Result<(), ParamError> {
    match value {
        Some(_) => Err(ParamError::new(field, format!("not a parameter of {why}; remove it"))),
        None => Ok(()),
    }
}

fn span(field: &str, value: f64, allow_zero: bool) -> Result<f64, ParamError> {
    let v = in_range(field, value, 0.0, 1e9)?;
    if !allow_zero && v == 0.0 {
        return Err(ParamError::new(field, format!("must be in (0, 1e9], got {v}")));
    }
    Ok(v)
}

impl PointSpec {
    /// The spec with every default filled in and every inapplicable field absent; validation is
    /// not implied (call [`PointSpec::validate`]).
    pub fn normalized(&self) -> Result<PointSpec, ParamError> {
        use defaults::*;
        let model = self.model.ok_or_else(|| ParamError::new("model", "required: one of \"one_site\", \"lattice\""))?;
        let control = self.control.unwrap_or_default();
        let mut s = self.clone();
        s.scene.get_or_insert_default();
        s.control = Some(control);
        s.seed.get_or_insert(SEED);
        s.alpha.get_or_insert(0.0);
        s.p.get_or_insert(0.0);
        s.dt.get_or_insert(DT);
        s.integrator.get_or_insert(Integrator::Euler);
        s.series_points.get_or_insert(SERIES_POINTS);
        match control {
            Control::Strain => {
                refuse_field("sigma", &self.sigma, "strain control (set \"control\": \"stress\" to impose sigma)")?;
                refuse_field("transient_time", &self.transient_time, "strain control (use transient_strain)")?;
                refuse_field("window_time", &self.window_time, "strain control (use window_strain)")?;
                s.gd.get_or_insert(GD);
            }
            Control::Stress => {
                refuse_field("gd", &self.gd, "stress control (set \"control\": \"strain\" to impose gd)")?;
                refuse_field("transient_strain", &self.transient_strain, "stress control (use transient_time)")?;
                refuse_field("window_strain", &self.window_strain, "stress control (use window_time)")?;
                if self.sigma.is_none() {
                    return Err(ParamError::new("sigma", "required under stress control"));
                }
                s.transient_time.get_or_insert(TRANSIENT_TIME);
                s.window_time.get_or_insert(WINDOW_TIME);
            }
        }
        match model {
            ModelKind::OneSite => {
                refuse_field("L", &self.l, "model one_site")?;
                refuse_field("maps", &self.maps, "model one_site")?;
                s.b.get_or_insert(B_ONE_SITE);
                let potential = *s.potential.get_or_insert(PotentialKind::Smooth);
                if control == Control::Strain {
                    s.k.get_or_insert(K);
                    s.transient_strain.get_or_insert(ONE_SITE_TRANSIENT_PERIODS * potential.period());
                    s.window_strain.get_or_insert(ONE_SITE_WINDOW_PERIODS * potential.period());
                } else {
                    refuse_field("k", &self.k, "stress control (no spring)")?;
                }
            }
            ModelKind::Lattice => {
                refuse_field("k", &self.k, "model lattice (the lattice has no spring)")?;
                refuse_field("potential", &self.potential, "model lattice (its basins are always stochastic)")?;
                s.b.get_or_insert(B_LATTICE);
                s.l.get_or_insert(L);
                s.maps.get_or_insert_with(Vec::new);
                if let Some(m) = &mut s.maps {
                    m.sort();
                    m.dedup();
                }
                if control == Control::Strain {
                    s.transient_strain.get_or_insert(LATTICE_TRANSIENT_STRAIN);
                    s.window_strain.get_or_insert(LATTICE_WINDOW_STRAIN);
                }
            }
        }
        Ok(s)
    }

    /// Validates the whole spec into typed parameters. The error names the first bad field.
    pub fn validate(&self) -> Result<Point, ParamError> {
        let s = self.normalized()?;
        let get = |v: Option<f64>| v.expect("filled by normalized");
        let material = Material::new(get(s.alpha), get(s.b), get(s.p))?;
        let integrator = s.integrator.unwrap_or_default();
        let (drive, transient, window, rate) = match s.control.unwrap_or_default() {
            Control::Strain => {
                let drive = Drive::strain(get(s.gd))?;
                let gd = get(s.gd);
                if gd == 0.0 {
                    return Err(ParamError::new(
                        "gd",
                        format!("must be in (0, {}] for a steady-state point", limits::GD_MAX),
                    ));
                }
                let tr = span("transient_strain", get(s.transient_strain), true)?;
                let win = span("window_strain", get(s.window_strain), false)?;
                (drive, Span::Strain(tr), Span::Strain(win), gd)
            }
            Control::Stress => {
                let drive = Drive::stress(get(s.sigma))?;
                let tr = span("transient_time", get(s.transient_time), true)?;
                let win = span("window_time", get(s.window_time), false)?;
                (drive, Span::Time(tr), Span::Time(win), 1.0)
            }
        };
        let series_points = s.series_points.unwrap_or_default();
        if series_points > MAX_SERIES_POINTS {
            return Err(ParamError::new(
                "series_points",
                format!("must be in [0, {MAX_SERIES_POINTS}], got {series_points}"),
            ));
        }
        let protocol = Protocol { transient, window, series_points, seed: s.seed.unwrap_or_default() };
        let time = |sp: Span| match sp {
            Span::Strain(x) => x / rate,
            Span::Time(x) => x,
        };
        let total_time = time(transient) + time(window);
        let dt = get(s.dt);
        let (point, sites) = match s.model.expect("checked by normalized") {
            ModelKind::OneSite => {
                let potential = s.potential.unwrap_or(PotentialKind::Smooth);
                let k = s.k.unwrap_or(defaults::K);
                let params = OneSiteParams::new(material, potential, drive, k, dt, integrator)?;
                (Point::OneSite { params, protocol }, 1.0)
            }
            ModelKind::Lattice => {
                let size = SystemSize::new(s.l.unwrap_or(defaults::L))?;
                let params = LatticeParams::new(size, material, drive, dt, integrator)?;
                let maps = s.maps.clone().unwrap_or_default();
                (Point::Lattice { params, protocol, maps }, size.sites() as f64)
            }
        };
        let site_steps = total_time / dt * sites * integrator.stages() as f64;
        if site_steps > MAX_SITE_STEPS {
            let field = if matches!(window, Span::Strain(_)) { "window_strain" } else { "window_time" };
            return Err(ParamError::new(
                field,
                format!(
                    "the point would take {site_steps:.2e} site-steps (more than {MAX_SITE_STEPS:.0e}); shorten the spans, raise gd or shrink L"
                ),
            ));
        }
        Ok(point)
    }
}
