//! Normalization: a [`PointSpec`] with every default filled in (through its preset) and every
//! field that does not apply to its scene, model or control refused, as a [`NormalizedSpec`];
//! which scenes chain.

use crate::params::{lattice_dt_bound, one_site_dt_bound, ParamError};
use crate::potential::PotentialKind;
use crate::preset::Preset;
use crate::spec::fields::{defaults, Field, PointSpec, FIELDS};
use crate::spec::kinds::{Control, Critical, MapKind, ModelKind, SceneKind};

/// A point spec with every default filled in and every field that does not apply refused: made
/// only by [`PointSpec::normalized`], so what is validated, hashed and run is normalized exactly
/// once. It serializes as the spec it wraps (the canonical JSON a point's key hashes).
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize), serde(transparent))]
pub struct NormalizedSpec(pub(super) PointSpec);

impl std::ops::Deref for NormalizedSpec {
    type Target = PointSpec;
    fn deref(&self) -> &PointSpec {
        &self.0
    }
}

impl NormalizedSpec {
    /// The spec itself (for a reply or an outcome, which carry the normalized fields as written).
    pub fn into_spec(self) -> PointSpec {
        self.0
    }

    /// Whether its run draws random numbers, so that its seed matters: every lattice does (its
    /// basins), the one-site model only with the stochastic potential, and then not for local
    /// friction's quasi-static critical stress (the equilibrium branch averaged over the basins,
    /// with no stepping); otherwise every seed gives the same bits.
    pub fn draws_random_numbers(&self) -> bool {
        let s = &self.0;
        if s.model != Some(ModelKind::OneSite) {
            return true;
        }
        let quasi_static =
            s.scene == Some(SceneKind::LocalFriction) && s.critical.unwrap_or_default() == Critical::QuasiStatic;
        s.potential == Some(PotentialKind::Stochastic) && !quasi_static
    }
}

/// A search's first run and budget: the user's, else the preset's `defaults`, a default clipped
/// to the user's other field so that a budget alone (`{"max_strain": 3}`) caps the first run
/// (and a first run alone raises the budget) instead of clashing with a field the user never
/// set. Both given and in the wrong order stay so, for `protocol` to refuse.
fn first_run_and_budget(
    (first, most): (Option<f64>, Option<f64>),
    (first_default, most_default): (f64, f64),
) -> (f64, f64) {
    match (first, most) {
        (Some(a), Some(b)) => (a, b),
        // A budget out of range is refused as itself, not through a first run clipped to it.
        (None, Some(b)) if b > 0.0 => (first_default.min(b), b),
        (None, Some(b)) => (first_default, b),
        (Some(a), None) => (a, most_default.max(a)),
        (None, None) => (first_default, most_default),
    }
}

/// The first run of a chained point (`start_from`), as a fraction of the preset's: it starts
/// near its steady state, and the checks double the run while they fail.
pub const CHAINED_FIRST_RUN: f64 = 0.25;
/// From this `alpha` on, a chained point's first run is the preset's whole first run: the
/// volume-shear coupling keeps the state handed on from the faster rate (dilated) for strains
/// longer than a quarter run, flat to every check (docs/CONTINUATION.md: at alpha = 0.4, L = 64,
/// gd 1 -> 0.3, a first run of 25 stopped 3.9 % high, 7 errors from the reference, with the volume
/// 5 % above its steady value); the lattice started uniform has long-lived states there too
/// ([`crate::preset::Preset::min_strain`]).
pub const CHAINED_LONG_LIVED_ALPHA: f64 = 0.3;

/// Whether points of `scene` may start from another's end state and hand on their own: those
/// that reach a lattice's steady state and average it ([`crate::scenes::steady`]).
pub fn chains(scene: SceneKind, model: ModelKind) -> bool {
    model == ModelKind::Lattice
        && matches!(
            scene,
            SceneKind::SteadyState | SceneKind::FlowCurve | SceneKind::FailureEnvelope | SceneKind::NonUniformYielding
        )
}

/// [`chains`], or why a point of `scene` and `model` cannot continue from another's end state.
pub fn can_chain(scene: SceneKind, model: ModelKind) -> Result<(), ParamError> {
    if !chains(scene, model) {
        return Err(ParamError::new(
            "start_from",
            format!(
                "not a parameter of scene {} with model {}: only lattice steady_state, flow_curve, failure_envelope and non_uniform_yielding points continue from another's end state",
                scene.name(),
                if model == ModelKind::Lattice { "lattice" } else { "one_site" }
            ),
        ));
    }
    Ok(())
}

fn check_start_from(scene: SceneKind, model: ModelKind, from: &str) -> Result<(), ParamError> {
    can_chain(scene, model)?;
    let hex = from.strip_prefix("point ").filter(|h| h.len() == 16 && h.bytes().all(|b| b.is_ascii_hexdigit()));
    if hex.is_none() {
        return Err(ParamError::new(
            "start_from",
            format!("must be a point's identity, \"point \" and 16 hex digits, got {from:?}"),
        ));
    }
    Ok(())
}

/// What normalization settles before it fills a model's fields: the scene, control and preset.
#[derive(Debug, Clone, Copy)]
struct Settled {
    scene: SceneKind,
    control: Control,
    preset: Preset,
}

/// The fields of the annealed sample's protocol, refused in every other scene.
const ANNEALED_FIELDS: [&str; 6] =
    ["prep_strain", "anneal_time", "anneal_diffusion", "load_strain", "map_window", "anneal_uniform"];

impl PointSpec {
    /// The spec with every default filled in; fields that do not apply are refused. Validation of
    /// values is not implied (call [`NormalizedSpec::validate`]).
    ///
    /// In order: the scene's model and control, the fields of other scenes refused, then the
    /// defaults every point shares, the drive's, and the model's (one-site or lattice), each
    /// refusing what its model or control does not use.
    pub fn normalized(&self) -> Result<NormalizedSpec, ParamError> {
        let scene = self.scene.unwrap_or_default();
        let model = self.model_of(scene)?;
        let control = self.control_of(scene)?;
        if scene == SceneKind::LocalFriction && self.critical.unwrap_or_default() == Critical::QuasiStatic {
            return self.normalized_quasi_static();
        }
        self.refuse_other_scenes(scene, model)?;
        let mut s = self.with_shared_defaults(scene, model, control);
        let settled = Settled { scene, control, preset: s.preset.expect("filled above") };
        self.fill_drive(&mut s, scene, control)?;
        match model {
            ModelKind::OneSite => self.fill_one_site(&mut s, settled)?,
            ModelKind::Lattice => self.fill_lattice(&mut s, settled)?,
        }
        Ok(NormalizedSpec(s))
    }

    /// The model `scene` runs, or the point's own where the scene leaves it open.
    fn model_of(&self, scene: SceneKind) -> Result<ModelKind, ParamError> {
        match (scene.model(), self.model) {
            (Some(m), None) => Ok(m),
            (Some(m), Some(given)) if m != given => {
                Err(ParamError::new("model", format!("scene {} runs model {} only", scene.name(), m.name())))
            }
            (_, Some(given)) => Ok(given),
            (None, None) => Err(ParamError::new("model", "required: one of \"one_site\", \"lattice\"")),
        }
    }

    /// The control: stress control is for `steady_state` only.
    fn control_of(&self, scene: SceneKind) -> Result<Control, ParamError> {
        let control = self.control.unwrap_or_default();
        if control == Control::Stress && scene != SceneKind::SteadyState {
            return Err(ParamError::new(
                "control",
                format!("scene {} is strain-controlled; use steady_state for stress control", scene.name()),
            ));
        }
        Ok(control)
    }

    /// The first of `names` (fields of [`FIELDS`]) the spec gives, refused as not a parameter
    /// of `why`.
    fn refuse_given(&self, names: &[&str], why: &str) -> Result<(), ParamError> {
        let given = |name: &&&str| (Field::named(name).expect("a field of FIELDS").given)(self);
        match names.iter().find(given) {
            Some(name) => Err(ParamError::new(*name, format!("not a parameter of {why}; remove it"))),
            None => Ok(()),
        }
    }

    /// Refuses the fields that belong to another scene (local friction's `critical`, slip's
    /// `windows`, the annealed sample's protocol) and a `start_from` where the scene does not
    /// chain.
    fn refuse_other_scenes(&self, scene: SceneKind, model: ModelKind) -> Result<(), ParamError> {
        let of_scene = format!("scene {}", scene.name());
        if scene != SceneKind::LocalFriction {
            self.refuse_given(&["critical"], &of_scene)?;
        }
        if scene != SceneKind::SlipOrientation {
            self.refuse_given(&["windows"], &of_scene)?;
        }
        if let Some(from) = &self.start_from {
            check_start_from(scene, model, from)?;
        }
        if scene != SceneKind::Annealed {
            self.refuse_given(&ANNEALED_FIELDS, &of_scene)?;
        }
        Ok(())
    }

    /// The spec with what every point shares filled in: scene, model, control, seed, alpha, p,
    /// preset, and the preset's integrator and series rows.
    fn with_shared_defaults(&self, scene: SceneKind, model: ModelKind, control: Control) -> PointSpec {
        let mut s = self.clone();
        s.scene = Some(scene);
        s.model = Some(model);
        s.control = Some(control);
        s.seed.get_or_insert(defaults::SEED);
        s.alpha.get_or_insert(0.0);
        s.p.get_or_insert(0.0);
        let preset = *s.preset.get_or_insert_with(Preset::default);
        s.integrator.get_or_insert(preset.integrator());
        s.series_points.get_or_insert(defaults::SERIES_POINTS);
        s
    }

    /// The drive: under strain control the scene's rate (and no imposed stress or time spans),
    /// under stress control the required `sigma` (and no rate or strain spans).
    fn fill_drive(&self, s: &mut PointSpec, scene: SceneKind, control: Control) -> Result<(), ParamError> {
        use defaults::*;
        match control {
            Control::Strain => {
                self.refuse_given(&["sigma"], "strain control (set \"control\": \"stress\" to impose sigma)")?;
                self.refuse_given(&["transient_time"], "strain control (use transient_strain)")?;
                self.refuse_given(&["window_time"], "strain control (use window_strain)")?;
                s.gd.get_or_insert(match scene {
                    SceneKind::FailureEnvelope => ENVELOPE_GD,
                    SceneKind::LocalFriction => LOCAL_FRICTION_GD,
                    SceneKind::Annealed => ANNEAL_GD,
                    _ => GD,
                });
            }
            Control::Stress => {
                self.refuse_given(&["gd"], "stress control (set \"control\": \"strain\" to impose gd)")?;
                self.refuse_given(&["transient_strain"], "stress control (use transient_time)")?;
                self.refuse_given(&["window_strain"], "stress control (use window_time)")?;
                if self.sigma.is_none() {
                    return Err(ParamError::new("sigma", "required under stress control"));
                }
            }
        }
        Ok(())
    }

    /// The one-site model: no lattice fields and no search (its spans are fixed), the scene's
    /// B and potential, the spring under strain control, and a stable `dt`.
    fn fill_one_site(&self, s: &mut PointSpec, settled: Settled) -> Result<(), ParamError> {
        let Settled { scene, control, preset } = settled;
        use defaults::*;
        self.refuse_given(&["L", "maps"], "model one_site")?;
        self.refuse_given(&["precision"], "model one_site (it computes in f64)")?;
        self.refuse_given(
            &["replicas", "max_strain", "max_time", "min_strain", "min_time", "target"],
            "model one_site (its spans are fixed: transient_strain and window_strain)",
        )?;
        let (factor, transient) = (preset.window_factor(), preset.transient_factor());
        if control == Control::Stress {
            s.transient_time.get_or_insert(transient * TRANSIENT_TIME);
            s.window_time.get_or_insert(factor * WINDOW_TIME);
        }
        let (b, potential) = if scene == SceneKind::LocalFriction {
            if self.potential.is_some_and(|p| p != PotentialKind::Stochastic) {
                return Err(ParamError::new("potential", "scene local_friction uses the stochastic potential only"));
            }
            // The lattice's B, so that phi0 describes one element of the lattice.
            (B_LATTICE, PotentialKind::Stochastic)
        } else {
            (B_ONE_SITE, PotentialKind::Smooth)
        };
        s.b.get_or_insert(b);
        let potential = *s.potential.get_or_insert(potential);
        if control == Control::Strain {
            s.k.get_or_insert(K);
            let (tr, win) = if scene == SceneKind::LocalFriction {
                (LOCAL_FRICTION_TRANSIENT_STRAIN, LOCAL_FRICTION_WINDOW_STRAIN)
            } else {
                (ONE_SITE_TRANSIENT_PERIODS * potential.period(), ONE_SITE_WINDOW_PERIODS * potential.period())
            };
            s.transient_strain.get_or_insert(transient * tr);
            s.window_strain.get_or_insert(factor * win);
        } else {
            self.refuse_given(&["k"], "stress control (no spring)")?;
        }
        // Values are checked by `validate`; here a missing one only needs a stand-in.
        let bound = one_site_dt_bound(
            s.b.unwrap_or(0.0),
            s.alpha.unwrap_or(0.0),
            potential.bounds(),
            s.k.unwrap_or(0.0).max(0.0),
        );
        s.dt.get_or_insert(preset.dt_for(bound));
        Ok(())
    }

    /// The lattice: no spring or potential of its own, the scene's size and maps, the search
    /// for the steady state (replicas, first run and budget, targets), the scene's spans and a
    /// stable `dt`.
    fn fill_lattice(&self, s: &mut PointSpec, settled: Settled) -> Result<(), ParamError> {
        let Settled { scene, control, preset } = settled;
        use defaults::*;
        self.refuse_given(&["k"], "model lattice (the lattice has no spring)")?;
        self.refuse_given(&["potential"], "model lattice (its basins are always stochastic)")?;
        s.b.get_or_insert(B_LATTICE);
        s.precision.get_or_insert(preset.precision());
        s.l.get_or_insert(match scene {
            SceneKind::NonUniformYielding => NON_UNIFORM_L,
            SceneKind::Annealed => ANNEAL_L,
            SceneKind::FlowCurve | SceneKind::SlipOrientation => 64,
            _ => L,
        });
        self.fill_maps(s, scene)?;
        self.fill_search(s, settled)?;
        self.fill_lattice_spans(s, settled)?;
        // The targets set the precision at which the steady state is judged, and an
        // open-ended average runs until they are met.
        let target = self.target.clone().unwrap_or_else(|| preset.targets(control));
        s.target = Some(target.into_iter().map(|(k, v)| (k, v.normalized())).collect());
        if scene == SceneKind::SlipOrientation {
            s.windows.get_or_insert(((preset.window_factor() * SLIP_WINDOWS as f64).round() as u32).max(1));
        }
        // Values are checked by `validate`; here a missing one only needs a stand-in.
        s.dt.get_or_insert(preset.dt_for(lattice_dt_bound(s.b.unwrap_or(0.0), s.alpha.unwrap_or(0.0))));
        Ok(())
    }

    /// A lattice's maps: asked of `steady_state`, always those of `non_uniform_yielding`, none
    /// elsewhere; sorted, each once.
    fn fill_maps(&self, s: &mut PointSpec, scene: SceneKind) -> Result<(), ParamError> {
        match scene {
            SceneKind::SteadyState => {
                s.maps.get_or_insert_with(Vec::new);
            }
            SceneKind::NonUniformYielding => {
                s.maps.get_or_insert_with(|| vec![MapKind::AccumulatedE2, MapKind::E1, MapKind::Activity]);
            }
            _ => self.refuse_given(
                &["maps"],
                &format!("scene {} (it returns its own maps or none; use steady_state for maps)", scene.name()),
            )?,
        }
        if let Some(m) = &mut s.maps {
            m.sort();
            m.dedup();
        }
        Ok(())
    }

    /// A lattice's search for its steady state: its replicas (one for the scenes that measure
    /// one sample), and the first run and budget in the control's unit (a chained point's first
    /// run shorter, [`CHAINED_FIRST_RUN`]).
    fn fill_search(&self, s: &mut PointSpec, settled: Settled) -> Result<(), ParamError> {
        let Settled { scene, control, preset } = settled;
        let single = matches!(scene, SceneKind::NonUniformYielding | SceneKind::Annealed);
        if single && self.replicas.is_some_and(|r| r != 1) {
            return Err(ParamError::new(
                "replicas",
                format!("must be 1 for scene {} (it measures one sample's maps and curves)", scene.name()),
            ));
        }
        s.replicas.get_or_insert(if single { 1 } else { preset.replicas() });
        // A chained point starts near its steady state: its first run need only hold the
        // transient of the change and a window.
        let short = self.start_from.is_some() && s.alpha.unwrap_or(0.0) < CHAINED_LONG_LIVED_ALPHA;
        let first_run_factor = if short { CHAINED_FIRST_RUN } else { 1.0 };
        // The other control's budget and first run are refused, naming this control's.
        let (unit, other) = match control {
            Control::Strain => ("strain", "time"),
            Control::Stress => ("time", "strain"),
        };
        for bound in ["max", "min"] {
            let why = format!("{} control (use {bound}_{unit})", control.name());
            self.refuse_given(&[format!("{bound}_{other}").as_str()], &why)?;
        }
        let (given, (first_default, most_default)) = match control {
            Control::Strain => ((self.min_strain, self.max_strain), (preset.min_strain(), preset.max_strain())),
            Control::Stress => ((self.min_time, self.max_time), (preset.min_time(), preset.max_time())),
        };
        let (first, most) = first_run_and_budget(given, (first_default * first_run_factor, most_default));
        match control {
            Control::Strain => (s.min_strain, s.max_strain) = (Some(first), Some(most)),
            Control::Stress => (s.min_time, s.max_time) = (Some(first), Some(most)),
        }
        Ok(())
    }

    /// A lattice scene's fixed spans: the annealed sample's protocol, or the window where it
    /// defines a measurement (the maps' window, one slip-correlation window); the transient is
    /// detected unless given, and an average runs until its targets are met.
    fn fill_lattice_spans(&self, s: &mut PointSpec, settled: Settled) -> Result<(), ParamError> {
        let Settled { scene, control, preset } = settled;
        use defaults::*;
        if scene == SceneKind::Annealed {
            self.refuse_given(&["transient_strain"], "scene annealed (use prep_strain)")?;
            self.refuse_given(&["window_strain"], "scene annealed (use load_strain)")?;
            s.anneal_time.get_or_insert(ANNEAL_TIME);
            s.anneal_diffusion.get_or_insert(ANNEAL_DIFFUSION);
            s.anneal_uniform.get_or_insert(true);
            s.load_strain.get_or_insert(LOAD_STRAIN);
            s.map_window.get_or_insert(MAP_WINDOW);
            return Ok(());
        }
        let factor = preset.window_factor();
        let maps = s.maps.as_ref().is_some_and(|m| !m.is_empty());
        let window = match scene {
            SceneKind::SlipOrientation => Some(SLIP_WINDOW_STRAIN),
            SceneKind::NonUniformYielding => Some(NON_UNIFORM_WINDOW_STRAIN),
            _ if maps => Some(factor * LATTICE_WINDOW_STRAIN),
            _ => None,
        };
        match (control, window) {
            (Control::Strain, Some(w)) => {
                s.window_strain.get_or_insert(w);
            }
            (Control::Stress, Some(_)) => {
                s.window_time.get_or_insert(factor * WINDOW_TIME);
            }
            _ => {}
        }
        Ok(())
    }

    /// `local_friction` by quasi-static yielding uses the material only: every field of the
    /// dynamics is refused rather than silently ignored.
    fn normalized_quasi_static(&self) -> Result<NormalizedSpec, ParamError> {
        let why = "local_friction with \"critical\": \"quasi_static\" (no time stepping; set \"critical\": \"flow\" to use it)";
        // What it uses of the spec; `series_points: 0` asks for no series, which it has.
        const USED: [&str; 10] =
            ["scene", "model", "seed", "preset", "alpha", "B", "p", "potential", "critical", "series_points"];
        let refused = FIELDS.iter().filter(|f| !USED.contains(&f.name)).find(|f| (f.given)(self));
        let series = self.series_points.is_some_and(|n| n > 0).then_some("series_points");
        if let Some(name) = refused.map(|f| f.name).or(series) {
            return Err(ParamError::new(name, format!("does not apply to {why}")));
        }
        if self.potential.is_some_and(|p| p != PotentialKind::Stochastic) {
            return Err(ParamError::new("potential", "scene local_friction uses the stochastic potential only"));
        }
        Ok(NormalizedSpec(PointSpec {
            scene: Some(SceneKind::LocalFriction),
            model: Some(ModelKind::OneSite),
            seed: Some(self.seed.unwrap_or(defaults::SEED)),
            preset: Some(self.preset.unwrap_or_default()),
            alpha: Some(self.alpha.unwrap_or(0.0)),
            b: Some(self.b.unwrap_or(defaults::B_LATTICE)),
            p: Some(self.p.unwrap_or(0.0)),
            potential: Some(PotentialKind::Stochastic),
            series_points: Some(0),
            critical: Some(Critical::QuasiStatic),
            ..Default::default()
        }))
    }
}

/// How a preset fills what a point leaves unset.
#[cfg(test)]
mod tests {
    use super::*;
    use crate::integrator::Integrator;
    use crate::spec::target::TargetValue;

    /// The claim holds against runs: a point that says it draws no random numbers gives the same
    /// scalars for two seeds, and one that says it does gives others.
    #[test]
    fn a_point_draws_random_numbers_exactly_when_its_seeds_differ() {
        use crate::potential::PotentialKind::{Smooth, Stochastic};
        let one_site = |scene, potential, critical| {
            let stepped = scene == SceneKind::OneSiteFlowCurve;
            PointSpec {
                scene: Some(scene),
                model: Some(ModelKind::OneSite),
                potential: Some(potential),
                critical,
                alpha: Some(0.3),
                gd: stepped.then_some(1.0),
                transient_strain: stepped.then_some(5.0),
                window_strain: stepped.then_some(10.0),
                ..Default::default()
            }
        };
        for (spec, draws) in [
            (one_site(SceneKind::OneSiteFlowCurve, Smooth, None), false),
            (one_site(SceneKind::OneSiteFlowCurve, Stochastic, None), true),
            (one_site(SceneKind::LocalFriction, Stochastic, None), false),
            (one_site(SceneKind::LocalFriction, Stochastic, Some(Critical::QuasiStatic)), false),
        ] {
            assert_eq!(spec.normalized().unwrap().draws_random_numbers(), draws, "{spec:?}");
            let scalars = |seed| {
                let spec = PointSpec { seed: Some(seed), ..spec.clone() };
                let out = crate::run::run_point(&spec, &mut crate::observe::Silent).unwrap();
                out.scalars.iter().map(|x| x.value.to_bits()).collect::<Vec<_>>()
            };
            assert_eq!(scalars(1) != scalars(2), draws, "{spec:?}");
        }
    }

    fn flow(preset: Option<Preset>) -> NormalizedSpec {
        PointSpec { scene: Some(SceneKind::FlowCurve), preset, ..Default::default() }.normalized().expect("valid")
    }

    #[test]
    fn presets_fill_dt_integrator_budgets_and_targets() {
        let standard = flow(None);
        assert_eq!(standard.preset, Some(Preset::Standard));
        assert_eq!((standard.dt, standard.integrator), (Some(0.01), Some(Integrator::Euler)));
        let draft = flow(Some(Preset::Draft));
        let fine = flow(Some(Preset::Fine));
        assert_eq!((draft.dt, draft.integrator), (Some(0.02), Some(Integrator::Euler)));
        assert_eq!((fine.dt, fine.integrator), (Some(0.01), Some(Integrator::Heun)));
        // An average detects its transient and runs to its targets: no fixed spans.
        for s in [&draft, &standard, &fine] {
            assert_eq!((s.transient_strain, s.window_strain), (None, None));
        }
        assert_eq!((draft.replicas, standard.replicas, fine.replicas), (Some(2), Some(4), Some(8)));
        assert_eq!((draft.min_strain, standard.min_strain), (Some(20.0), Some(100.0)));
        assert_eq!((draft.max_strain, standard.max_strain), (Some(40.0), Some(400.0)));
        let target = standard.target.clone().unwrap();
        assert_eq!(target["sigma"], TargetValue::Text("0.25%".into()));
        assert_eq!(target["e1"], TargetValue::Text("1%".into()));
        let slip = |preset| {
            PointSpec { scene: Some(SceneKind::SlipOrientation), preset: Some(preset), ..Default::default() }
                .normalized()
                .unwrap()
        };
        let windows = |p| slip(p).windows;
        assert_eq!(
            (windows(Preset::Draft), windows(Preset::Standard), windows(Preset::Fine)),
            (Some(5), Some(10), Some(20))
        );
        // Slip windows are measurements: fixed; the targets still judge the steady state.
        assert_eq!(slip(Preset::Standard).window_strain, Some(0.2));
        assert_eq!(slip(Preset::Standard).target, Some(Preset::Standard.targets(Control::Strain)));
    }

    /// `{"max_strain": 3}` alone was refused for the preset's `min_strain` of 100, a field the
    /// user never set: a budget alone caps the first run, a first run alone raises the budget.
    #[test]
    fn a_budget_alone_caps_the_presets_first_run() {
        let with = |min_strain, max_strain| {
            PointSpec { scene: Some(SceneKind::FlowCurve), min_strain, max_strain, ..Default::default() }.normalized()
        };
        let capped = with(None, Some(3.0)).unwrap();
        assert_eq!((capped.min_strain, capped.max_strain), (Some(3.0), Some(3.0)));
        assert!(capped.validate().is_ok());
        let raised = with(Some(500.0), None).unwrap();
        assert_eq!((raised.min_strain, raised.max_strain), (Some(500.0), Some(500.0)));
        // Both given in the wrong order: the user's own clash, named.
        let e = with(Some(10.0), Some(3.0)).and_then(|n| n.validate()).unwrap_err();
        assert_eq!(e.field, "min_strain");
    }

    #[test]
    fn explicit_fields_win_over_the_preset() {
        let s = PointSpec {
            scene: Some(SceneKind::FlowCurve),
            preset: Some(Preset::Fine),
            dt: Some(0.01),
            integrator: Some(Integrator::Euler),
            replicas: Some(3),
            target: Some([("sigma".to_string(), TargetValue::Absolute(0.01))].into()),
            ..Default::default()
        }
        .normalized()
        .unwrap();
        assert_eq!((s.dt, s.integrator, s.replicas), (Some(0.01), Some(Integrator::Euler), Some(3)));
        assert_eq!(s.target, Some([("sigma".to_string(), TargetValue::Absolute(0.01))].into()));
        // A user's targets replace the preset's whole.
        assert!(!s.target.as_ref().unwrap().contains_key("e1"));
    }

    #[test]
    fn a_preset_never_asks_for_an_unstable_step() {
        // B = 100 lowers the lattice bound to 0.02: draft's 0.02 is capped at 0.8 of it.
        let s = PointSpec {
            scene: Some(SceneKind::FlowCurve),
            preset: Some(Preset::Draft),
            b: Some(100.0),
            ..Default::default()
        };
        let n = s.normalized().unwrap();
        let bound = crate::params::lattice_dt_bound(100.0, 0.0);
        assert!((n.dt.unwrap() - 0.8 * bound).abs() < 1e-15, "dt {:?}, bound {bound}", n.dt);
        assert!(s.normalized().and_then(|n| n.validate()).is_ok());
        for preset in Preset::ALL {
            for b in [0.05, 4.0, 50.0, 100.0] {
                for alpha in [-1.0, 0.0, 1.0] {
                    let s = PointSpec {
                        scene: Some(SceneKind::FlowCurve),
                        preset: Some(preset),
                        b: Some(b),
                        alpha: Some(alpha),
                        ..Default::default()
                    };
                    assert!(
                        s.normalized().and_then(|n| n.validate()).is_ok(),
                        "{preset:?} B = {b} alpha = {alpha}: {:?}",
                        s.normalized().and_then(|n| n.validate()).err()
                    );
                }
            }
        }
    }
}
