//! Validation: a [`NormalizedSpec`] into a typed [`Point`] whose parameters cannot be wrong, the
//! first bad field named with its allowed range.

use crate::lattice::LatticeParams;
use crate::observable::Observable;
use crate::one_site::OneSiteParams;
use crate::params::{in_range, limits, Drive, Material, ParamError, SystemSize};
use crate::potential::PotentialKind;
use crate::spec::fields::{
    defaults, MAX_DIFFUSION_DT, MAX_REPLICAS, MAX_SERIES_POINTS, MAX_SITE_STEPS, MAX_SPAN, MAX_WINDOWS,
};
use crate::spec::kinds::{Control, Critical, ModelKind, SceneKind};
use crate::spec::normalize::NormalizedSpec;
use crate::spec::point::{AnnealProtocol, Point, PointRun, Protocol, Span};
use crate::spec::target::Target;

fn span(field: &str, value: f64, allow_zero: bool) -> Result<f64, ParamError> {
    let v = in_range(field, value, 0.0, MAX_SPAN)?;
    if !allow_zero && v == 0.0 {
        return Err(ParamError::new(field, format!("must be in (0, {MAX_SPAN:e}], got {v}")));
    }
    Ok(v)
}

impl NormalizedSpec {
    /// Validates the whole spec into typed parameters. The error names the first bad field.
    pub fn validate(&self) -> Result<Point, ParamError> {
        let s = self;
        let get = |v: Option<f64>| v.expect("filled by normalized");
        let scene = s.scene.unwrap_or_default();
        let material = Material::new(get(s.alpha), get(s.b), get(s.p))?;
        if s.critical == Some(Critical::QuasiStatic) {
            let (alpha, b) = (get(s.alpha), get(s.b));
            let least = crate::coupling::UNIQUE_E1 * alpha * alpha;
            if b <= least {
                return Err(ParamError::new(
                    "B",
                    format!(
                        "must exceed {least:.4} (= 1.54 alpha^2) for a unique volume equilibrium under \"critical\": \"quasi_static\", got {b}; use \"critical\": \"flow\""
                    ),
                ));
            }
            return Ok(Point {
                scene,
                seed: s.seed.unwrap_or_default(),
                series_points: 0,
                run: PointRun::LocalYield { material },
            });
        }
        let integrator = s.integrator.unwrap_or_default();
        let dt = get(s.dt);
        let series_points = s.series_points.unwrap_or_default();
        if series_points > MAX_SERIES_POINTS {
            return Err(ParamError::new(
                "series_points",
                format!("must be in [0, {MAX_SERIES_POINTS}], got {series_points}"),
            ));
        }
        let drive = match s.control.unwrap_or_default() {
            Control::Strain => {
                let gd = get(s.gd);
                Drive::strain(gd)?;
                if gd == 0.0 {
                    return Err(ParamError::new(
                        "gd",
                        format!("must be in (0, {}] for a point that is strained", limits::GD_MAX),
                    ));
                }
                Drive::Strain { gd }
            }
            Control::Stress => Drive::stress(get(s.sigma))?,
        };
        let protocol = || s.protocol(drive);
        let lattice = || -> Result<LatticeParams, ParamError> {
            let size = SystemSize::new(s.l.unwrap_or(defaults::L))?;
            Ok(LatticeParams::new(size, material, drive, dt, integrator)?
                .with_precision(s.precision.unwrap_or_default()))
        };
        let run = match s.model.expect("filled by normalized") {
            ModelKind::OneSite => {
                let potential = s.potential.unwrap_or(PotentialKind::Smooth);
                let params =
                    OneSiteParams::new(material, potential, drive, s.k.unwrap_or(defaults::K), dt, integrator)?;
                PointRun::OneSite { params, protocol: protocol()? }
            }
            ModelKind::Lattice => match scene {
                SceneKind::SlipOrientation => {
                    let windows = s.windows.unwrap_or(defaults::SLIP_WINDOWS);
                    if windows == 0 || windows > MAX_WINDOWS {
                        return Err(ParamError::new(
                            "windows",
                            format!("must be an integer in [1, {MAX_WINDOWS}], got {windows}"),
                        ));
                    }
                    PointRun::Slip { params: lattice()?, protocol: protocol()?, windows }
                }
                SceneKind::Annealed => {
                    let params = lattice()?;
                    let load_strain = span("load_strain", get(s.load_strain), false)?;
                    let map_window = span("map_window", get(s.map_window), false)?;
                    if map_window > 0.5 * load_strain {
                        return Err(ParamError::new(
                            "map_window",
                            format!("must be in (0, load_strain / 2 = {}], got {map_window}", 0.5 * load_strain),
                        ));
                    }
                    let diffusion = in_range("anneal_diffusion", get(s.anneal_diffusion), 0.0, MAX_DIFFUSION_DT / dt)?;
                    let mut prep = s.protocol(drive)?;
                    prep.transient = s.prep_strain.map(|x| span("prep_strain", x, true)).transpose()?.map(Span::Strain);
                    let protocol = AnnealProtocol {
                        prep,
                        anneal_time: span("anneal_time", get(s.anneal_time), true)?,
                        diffusion,
                        uniform: s.anneal_uniform.unwrap_or(true),
                        load_strain,
                        map_window,
                    };
                    PointRun::Annealed { params, protocol }
                }
                _ => PointRun::Lattice {
                    params: lattice()?,
                    protocol: protocol()?,
                    maps: s.maps.clone().unwrap_or_default(),
                },
            },
        };
        let point = Point { scene, seed: s.seed.unwrap_or_default(), series_points, run };
        let site_steps = point.site_steps();
        if site_steps > MAX_SITE_STEPS {
            let fixed = s.window_strain.is_some() || s.window_time.is_some() || s.model == Some(ModelKind::OneSite);
            let field = match (&point.run, drive, fixed) {
                (PointRun::Annealed { .. }, _, _) => "load_strain",
                (_, Drive::Strain { .. }, true) => "window_strain",
                (_, Drive::Stress { .. }, true) => "window_time",
                (_, Drive::Strain { .. }, false) => "max_strain",
                (_, Drive::Stress { .. }, false) => "max_time",
            };
            return Err(ParamError::new(
                field,
                format!("the point could take up to {site_steps:.2e} site-steps (more than {MAX_SITE_STEPS:.0e}); shorten the spans or max_strain, use fewer replicas, raise gd or shrink L"),
            ));
        }
        Ok(point)
    }

    /// The protocol of a normalized spec under `drive`: fixed spans where given, the budget,
    /// the least steady part, the targets and the replicas (one-site specs have fixed spans and
    /// nothing else).
    fn protocol(&self, drive: Drive) -> Result<Protocol, ParamError> {
        let opt_span = |name: &str, v: Option<f64>, allow_zero: bool| v.map(|x| span(name, x, allow_zero)).transpose();
        let (strain, names) = match drive {
            Drive::Strain { .. } => (true, ["transient_strain", "window_strain", "min_strain", "max_strain"]),
            Drive::Stress { .. } => (false, ["transient_time", "window_time", "min_time", "max_time"]),
        };
        let pick = |a: Option<f64>, b: Option<f64>| if strain { a } else { b };
        let to_span = |x: f64| if strain { Span::Strain(x) } else { Span::Time(x) };
        let transient = opt_span(names[0], pick(self.transient_strain, self.transient_time), true)?;
        let window = opt_span(names[1], pick(self.window_strain, self.window_time), false)?;
        if self.model == Some(ModelKind::OneSite) {
            let (Some(t), Some(w)) = (transient, window) else {
                unreachable!("normalized fills a one-site point's spans")
            };
            return Ok(Protocol::fixed(to_span(t), to_span(w)));
        }
        let first_run = span(names[2], pick(self.min_strain, self.min_time).expect("filled"), false)?;
        let budget = span(names[3], pick(self.max_strain, self.max_time).expect("filled"), false)?;
        if first_run > budget {
            return Err(ParamError::new(names[2], format!("must be at most {} = {budget}, got {first_run}", names[3])));
        }
        if let Some(t) = transient.filter(|&t| window.is_none() && t >= first_run) {
            return Err(ParamError::new(
                names[2],
                format!("must exceed {} = {t} (the first run includes the given transient), got {first_run}", names[0]),
            ));
        }
        let replicas = self.replicas.unwrap_or(1);
        if replicas == 0 || replicas > MAX_REPLICAS {
            return Err(ParamError::new(
                "replicas",
                format!("must be an integer in [1, {MAX_REPLICAS}], got {replicas}"),
            ));
        }
        let control = self.control.unwrap_or_default();
        let allowed: Vec<Observable> = Observable::ALL.into_iter().filter(|o| o.takes_target_under(control)).collect();
        let mut targets = Vec::new();
        for (name, value) in self.target.iter().flatten() {
            let field = format!("target.{name}");
            let observable = Observable::named(name).filter(|o| allowed.contains(o)).ok_or_else(|| {
                let names: Vec<String> = allowed.iter().map(|o| format!("\"{}\"", o.name())).collect();
                ParamError::new(&field, format!("not an observable with a target here; one of {}", names.join(", ")))
            })?;
            let tolerance = value.tolerance().map_err(|why| ParamError::new(&field, why))?;
            targets.push(Target { observable, tolerance });
        }
        Ok(Protocol {
            transient: transient.map(to_span),
            window: window.map(to_span),
            first_run: to_span(first_run),
            budget: to_span(budget),
            targets,
            replicas,
        })
    }
}

#[cfg(test)]
mod tests {
    use crate::spec::fields::PointSpec;
    use crate::spec::kinds::{Control, ModelKind};
    use crate::spec::target::TargetValue;

    /// A target names an observable of the registry that the point measures; any other name is
    /// refused, naming the target and the observables it may name.
    #[test]
    fn a_target_of_an_unknown_or_imposed_observable_is_refused() {
        let spec = |control, sigma, name: &str| PointSpec {
            model: Some(ModelKind::Lattice),
            control: Some(control),
            sigma,
            target: Some([(name.to_string(), TargetValue::Text("1%".into()))].into()),
            ..Default::default()
        };
        for (control, sigma, name, allowed) in [
            (Control::Strain, None, "plastic_rate", "\"sigma\", \"e1\", \"energy\""),
            (Control::Strain, None, "e3", "\"sigma\", \"e1\", \"energy\""),
            (Control::Strain, None, "gd", "\"sigma\", \"e1\", \"energy\""),
            (Control::Stress, Some(1.0), "sigma", "\"gd\", \"e1\", \"energy\""),
        ] {
            let e = spec(control, sigma, name).normalized().and_then(|n| n.validate()).expect_err(name);
            assert_eq!(e.field, format!("target.{name}"));
            assert!(e.to_string().contains(allowed), "{e}");
        }
        for (control, sigma, name) in [(Control::Strain, None, "energy"), (Control::Stress, Some(1.0), "gd")] {
            assert!(spec(control, sigma, name).normalized().and_then(|n| n.validate()).is_ok(), "{name}");
        }
    }
}
