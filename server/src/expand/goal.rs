//! A goal sweep's spec: the goal, the budget and the range of the goal's axis (`gd` for a flow
//! curve, `p` for an envelope, `alpha` for a slip-angle slope or a crossing), checked whole; and
//! each point the planner asks for, made by the ordinary expansion of the spec with that one
//! value (and its target and seed), so a round's points are validated and keyed like any sweep's.

use serde_json::{json, Value};
use yieldsweep_core::spec::Tolerance;

use super::*;
use crate::science::planner::kind::Kind;

/// What a goal sweep needs to plan its rounds: checked at submission and again from the stored
/// spec whenever a round is planned.
#[derive(Debug, Clone, PartialEq)]
pub struct GoalSweep {
    /// The goal's name as written (`herschel_bulkley.sigma_c`).
    pub name: String,
    /// Its planner, axis and observable.
    pub kind: Kind,
    pub tolerance: Tolerance,
    /// The values of `kind.axis` the planner chooses from (for a mean, from the lowest of its
    /// listed values to the highest).
    pub range: Range,
    /// A mean's listed values of `kind.axis`, each given seeds (empty for the other goals).
    pub values: Vec<f64>,
    pub budget_core_hours: f64,
    /// The seed of the first point at each value (`base.seed`, 1 by default); more points at a
    /// value take the seeds after it, so goal sweeps that differ only in it share no point.
    pub first_seed: u64,
    /// Whether its points take a per-point `target` of the observable (lattice points of a time
    /// average; one-site spans are fixed).
    pub targets: bool,
    /// Whether another seed at a value done is another measurement: the core says whether the
    /// point draws random numbers (a lattice does, a one-site point with the stochastic
    /// potential does, the smooth one does not).
    pub replicas: bool,
    /// Whether its points run as chains along the goal's axis (`"continue_along"`): each new
    /// point starts from the end state of the nearest point before it of its seed (for `gd`, at
    /// the slowest rate faster than it).
    pub chained: bool,
    /// One group per value of the alpha axis (one without it, or when alpha is the goal's
    /// axis), each with its fit and goal: the alpha axis's values, and each group's alpha as its
    /// points have it.
    groups: Vec<(Option<Value>, f64)>,
    /// The spec without its goal, budget, range and alpha axis.
    template: Value,
}

fn goal_names() -> String {
    planner::goals_by_scene()
}

impl GoalSweep {
    /// Checks a goal sweep's spec (`parsed` is `spec` parsed).
    pub fn of(spec: &Value, parsed: &SweepSpec) -> Result<GoalSweep, SpecError> {
        let Some(goals) = &parsed.goal else {
            return Err(
                SpecError::new("budget", "a budget is for a goal sweep").allowed("a \"goal\" beside the budget")
            );
        };
        let mut goals = goals.iter();
        let (Some((name, value)), None) = (goals.next(), goals.next()) else {
            return Err(SpecError::new("goal", "one goal per sweep").allowed(format!("one of {}", goal_names())));
        };
        let Some(scene) = parsed.scene else {
            return Err(SpecError::new("scene", "a goal sweep names its scene")
                .allowed(format!("a scene that serves goals: {}", goal_names())));
        };
        let served = planner::goals_of(scene.name());
        let field = format!("goal.{name}");
        if !served.contains(&name.as_str()) {
            let allowed = if served.is_empty() {
                format!("a scene that serves goals: {}", goal_names())
            } else {
                format!("one of: {}", served.join(", "))
            };
            return Err(
                SpecError::new(&field, format!("scene {} does not serve goal {name:?}", scene.name())).allowed(allowed)
            );
        }
        let kind = Kind::of(name).expect("every goal a scene serves has a kind");
        let axis_name = kind.axis;
        let tolerance = value.tolerance().map_err(|e| {
            SpecError::new(&field, e).allowed("a relative error \"x%\" in (0%, 100%] or an absolute error above 0")
        })?;
        let budget_allowed = format!("{{\"core_hours\": h}}, h in (0, {MAX_BUDGET_CORE_HOURS}]");
        let budget = match parsed.budget {
            None => return Err(SpecError::new("budget", "a goal sweep needs a budget").allowed(budget_allowed)),
            Some(Budget { core_hours })
                if core_hours.is_finite() && core_hours > 0.0 && core_hours <= MAX_BUDGET_CORE_HOURS =>
            {
                core_hours
            }
            Some(Budget { core_hours }) => {
                return Err(SpecError::new(
                    "budget.core_hours",
                    format!("must be in (0, {MAX_BUDGET_CORE_HOURS}], got {core_hours}"),
                )
                .allowed(budget_allowed));
            }
        };
        let planner_sets = |field: &str, what: &str| {
            SpecError::new(field, format!("the planner chooses {what} of a goal sweep"))
                .allowed(format!("leave {field} out"))
        };
        if parsed.seeds.is_some() {
            return Err(planner_sets("seeds", "the seeds"));
        }
        if parsed.keep_state {
            return Err(SpecError::new("keep_state", "a goal sweep keeps no final states (yet)")
                .allowed("leave keep_state out of a goal sweep"));
        }
        let chained = match &parsed.continue_along {
            None => false,
            Some(f) if f == axis_name && kind.takes_range() => true,
            Some(f) => {
                let (why, allowed) = if kind.takes_range() {
                    (
                        format!("goal {name} chooses the values of {axis_name}: its points run as chains along it, not {f:?}"),
                        format!("\"continue_along\": \"{axis_name}\", or leave it out"),
                    )
                } else {
                    (
                        format!("goal {name} is a mean over seeds: its points do not run as chains"),
                        "leave continue_along out".to_string(),
                    )
                };
                return Err(SpecError::new("continue_along", why).allowed(allowed));
            }
        };
        let base_axis = match axis_name {
            "gd" => parsed.base.gd.is_some(),
            "p" => parsed.base.p.is_some(),
            _ => parsed.base.alpha.is_some(),
        };
        for (set, what) in [(parsed.base.target.is_some(), "target"), (base_axis, axis_name)] {
            if set {
                return Err(planner_sets(&format!("base.{what}"), &format!("each point's {what}")));
            }
        }
        let default_scale = if axis_name == "gd" { Scale::Log } else { Scale::Linear };
        let range_allowed = if axis_name == "gd" {
            "{\"range\": [lo, hi], \"scale\": \"log\" or \"linear\"} with 0 < lo < hi".to_string()
        } else {
            "{\"range\": [lo, hi]} with lo < hi (\"scale\": \"linear\", or \"log\" with 0 < lo)".to_string()
        };
        let range_field = format!("axes.{axis_name}.range");
        let mut range = None;
        let mut values = Vec::new();
        let mut alphas = vec![None];
        for (field, axis_spec) in &parsed.axes {
            match (field.as_str(), axis_spec) {
                (f, AxisSpec::Range(..)) if f == axis_name && !kind.takes_range() => {
                    return Err(SpecError::new(
                        format!("axes.{axis_name}"),
                        format!("goal {name} is a mean over seeds at each value of {axis_name}: list them"),
                    )
                    .allowed(format!("a list of values of {axis_name}, [0, 0.2, 0.4]")));
                }
                (f, spec) if f == axis_name && !kind.takes_range() => {
                    let listed = axis(axis_name, spec, usize::MAX)?;
                    values = listed.values.iter().filter_map(Value::as_f64).collect();
                    values.sort_by(f64::total_cmp);
                    values.dedup();
                    range = Some(Range { lo: values[0], hi: values[values.len() - 1], scale: Scale::Linear });
                }
                (f, AxisSpec::Range(lo, hi, scale)) if f == axis_name => {
                    let scale = scale.unwrap_or(default_scale);
                    let positive = axis_name == "gd" || scale == Scale::Log;
                    if !(lo.is_finite() && hi.is_finite() && lo < hi && (!positive || 0.0 < *lo)) {
                        return Err(SpecError::new(
                            &range_field,
                            format!("[{lo}, {hi}] is not a range of {axis_name}"),
                        )
                        .allowed(range_allowed));
                    }
                    range = Some(Range { lo: *lo, hi: *hi, scale });
                }
                (f, _) if f == axis_name => {
                    return Err(SpecError::new(
                        format!("axes.{axis_name}"),
                        format!("a goal sweep's planner chooses the values of {axis_name}: give their range"),
                    )
                    .allowed(range_allowed));
                }
                (_, AxisSpec::Range(..)) => {
                    return Err(SpecError::new(
                        format!("axes.{field}.range"),
                        format!("only {axis_name} takes a range (the values goal {name} chooses)"),
                    )
                    .allowed(format!("a range on axes.{axis_name}")));
                }
                ("alpha", spec) if kind.groups_by_alpha() => {
                    alphas = axis("alpha", spec, usize::MAX)?.values.into_iter().map(Some).collect()
                }
                _ => {
                    let allowed = if kind.groups_by_alpha() {
                        format!("axes alpha (a fit per alpha) and {axis_name} (the range); other fields in base")
                    } else if kind.takes_range() {
                        format!("axis {axis_name} (the range); other fields in base")
                    } else {
                        format!("axis {axis_name} (its values); other fields in base")
                    };
                    return Err(SpecError::new(format!("axes.{field}"), format!("goal {name} does not vary {field}"))
                        .allowed(allowed));
                }
            }
        }
        let range = range.ok_or_else(|| {
            if kind.takes_range() {
                SpecError::new(
                    format!("axes.{axis_name}"),
                    format!("a goal sweep needs the range of {axis_name} its planner chooses from"),
                )
                .allowed(range_allowed.clone())
            } else {
                SpecError::new(
                    format!("axes.{axis_name}"),
                    format!("goal {name} needs the values of {axis_name} to give seeds"),
                )
                .allowed(format!("a list of values of {axis_name}, [0, 0.2, 0.4]"))
            }
        })?;
        let mut template = spec.clone();
        let object = template.as_object_mut().expect("a sweep spec is an object");
        object.remove("goal");
        object.remove("budget");
        object.remove("continue_along");
        if let Some(Value::Object(axes)) = object.get_mut("axes") {
            axes.remove(axis_name);
            axes.remove("alpha");
        }
        let mut sweep = GoalSweep {
            name: name.clone(),
            kind,
            tolerance,
            range,
            values,
            budget_core_hours: budget,
            first_seed: parsed.base.seed.unwrap_or(1),
            targets: false,
            replicas: false,
            chained,
            groups: Vec::new(),
            template,
        };
        // Each group's points at both ends of the range must be points the core accepts.
        for alpha in alphas {
            let mut group_alpha = 0.0;
            let ends = if sweep.values.is_empty() { vec![range.lo, range.hi] } else { sweep.values.clone() };
            for x in ends {
                let point = sweep.make(alpha.as_ref(), x, None, None, None).map_err(|e| {
                    if e.field.starts_with(&format!("axes.{axis_name}")) {
                        SpecError::new(&range_field, format!("{axis_name} = {x}: {}", e.reason))
                            .allowed(e.allowed.unwrap_or_default())
                    } else {
                        e
                    }
                })?;
                let (scene, model) = (point.spec.scene.unwrap_or_default(), point.spec.model.expect("normalized"));
                if chained {
                    yieldsweep_core::spec::can_chain(scene, model)
                        .map_err(|e| SpecError::new("continue_along", e.reason).allowed("leave continue_along out"))?;
                }
                sweep.targets =
                    model == ModelKind::Lattice && sweep.make(alpha.as_ref(), x, Some(1.0), None, None).is_ok();
                sweep.replicas = point.spec.normalized().is_ok_and(|n| n.draws_random_numbers());
                group_alpha = point.spec.alpha.unwrap_or_default();
            }
            sweep.groups.push((alpha, group_alpha));
        }
        Ok(sweep)
    }

    /// The alpha of each group, as its points have it.
    pub fn group_alphas(&self) -> Vec<f64> {
        self.groups.iter().map(|g| g.1).collect()
    }

    /// Each group's alpha and what its history is labelled: `α = 0.2` for a group per alpha;
    /// for the one group of a goal along alpha, the goal's result (`alpha_c`; for a mean, at the
    /// alpha farthest from its goal).
    pub fn group_labels(&self) -> Vec<(f64, String)> {
        let result = self.name.split_once('.').map_or(self.name.as_str(), |(_, r)| r);
        self.groups
            .iter()
            .map(|&(_, alpha)| {
                let label = if self.kind.groups_by_alpha() {
                    format!("α = {}", yieldsweep_core::analysis::sweep::AlphaKey::of(alpha).alpha())
                } else if self.kind.takes_range() {
                    result.to_string()
                } else {
                    format!("{result} (the α farthest from its goal)")
                };
                (alpha, label)
            })
            .collect()
    }

    /// The value of the goal's axis a point has (`None` if it has none).
    pub fn x_of(&self, spec: &PointSpec) -> Option<f64> {
        match self.kind.axis {
            "gd" => spec.gd,
            "p" => spec.p,
            _ => spec.alpha,
        }
    }

    /// The point of group `group` at `x` on the goal's axis, with a per-point target of its
    /// observable (an absolute error) and a seed when given.
    pub fn point(
        &self,
        group: usize,
        x: f64,
        target: Option<f64>,
        seed: Option<u64>,
    ) -> Result<PlannedPoint, SpecError> {
        self.make(self.groups[group].0.as_ref(), x, target, seed, None)
    }

    /// [`GoalSweep::point`] of a chain: starting from the end state of the point whose identity
    /// (`yieldsweep_core::snapshot::identity_of`) is `from`.
    pub fn point_after(
        &self,
        group: usize,
        x: f64,
        target: Option<f64>,
        seed: Option<u64>,
        from: &str,
    ) -> Result<PlannedPoint, SpecError> {
        self.make(self.groups[group].0.as_ref(), x, target, seed, Some(from))
    }

    fn make(
        &self,
        alpha: Option<&Value>,
        x: f64,
        target: Option<f64>,
        seed: Option<u64>,
        from: Option<&str>,
    ) -> Result<PlannedPoint, SpecError> {
        let mut spec = self.template.clone();
        let object = spec.as_object_mut().expect("a sweep spec is an object");
        let axes = object.entry("axes").or_insert_with(|| json!({}));
        axes[self.kind.axis] = json!([x]);
        if let Some(alpha) = alpha {
            axes["alpha"] = json!([alpha]);
        }
        let base = object.entry("base").or_insert_with(|| json!({}));
        if let Some(target) = target {
            base["target"] = json!({ self.kind.observable: target });
        }
        if let Some(seed) = seed {
            base["seed"] = json!(seed);
        }
        let mut sweep = match from {
            None => expand(&spec, 1)?,
            // The ordinary expansion refuses a start_from it was given: the planner sets it.
            Some(from) => {
                let mut parsed = parse_sweep(&spec)?;
                parsed.base.start_from = Some(from.to_string());
                expand_parsed(parsed, 1)?
            }
        };
        Ok(sweep.points.remove(0))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn one_site_goal() -> Value {
        json!({
            "scene": "one_site_flow_curve",
            "base": { "preset": "draft" },
            "axes": { "alpha": [0, 0.25], "gd": { "range": [0.01, 1], "scale": "log" } },
            "goal": { "herschel_bulkley.sigma_c": "1%" },
            "budget": { "core_hours": 0.1 },
        })
    }

    #[test]
    fn a_goal_sweep_expands_no_point_and_makes_the_planners() {
        let sweep = expand(&one_site_goal(), 10).unwrap();
        assert!(sweep.points.is_empty());
        let goal = sweep.goal.unwrap();
        assert_eq!((goal.group_alphas(), goal.targets), (vec![0.0, 0.25], false));
        assert_eq!(goal.range, Range { lo: 0.01, hi: 1.0, scale: Scale::Log });
        let p = goal.point(1, 0.1, None, None).unwrap();
        assert_eq!((p.spec.alpha, p.spec.gd, p.spec.scene), (Some(0.25), Some(0.1), Some(SceneKind::OneSiteFlowCurve)));
        // The same point as a plain sweep asks for it: the same key.
        let plain = json!({ "scene": "one_site_flow_curve", "base": { "preset": "draft", "alpha": 0.25 }, "axes": { "gd": [0.1] } });
        assert_eq!(p.key, expand(&plain, 1).unwrap().points[0].key);
    }

    #[test]
    fn a_lattice_goal_sweep_sets_targets_and_seeds() {
        let spec = json!({
            "scene": "flow_curve", "base": { "preset": "draft", "L": 16 },
            "axes": { "gd": { "range": [0.01, 1] } },
            "goal": { "herschel_bulkley.beta": 0.1 }, "budget": { "core_hours": 1 },
        });
        let goal = expand(&spec, 10).unwrap().goal.unwrap();
        assert!(goal.targets);
        let p = goal.point(0, 0.5, Some(0.01), Some(3)).unwrap();
        assert_eq!(p.seed, 3);
        assert_eq!(p.spec.target, Some([("sigma".to_string(), TargetValue::Absolute(0.01))].into()));
        assert_eq!((goal.first_seed, goal.point(0, 0.5, None, None).unwrap().seed), (1, 1));
    }

    /// A repeat of a goal sweep with other seeds: `base.seed` is the first point's seed at each rate.
    #[test]
    fn a_goal_sweeps_base_seed_is_its_first_seed() {
        let spec = json!({
            "scene": "flow_curve", "base": { "preset": "draft", "L": 16, "seed": 101 },
            "axes": { "gd": { "range": [0.01, 1] } },
            "goal": { "herschel_bulkley.sigma_c": "1%" }, "budget": { "core_hours": 1 },
        });
        let goal = expand(&spec, 10).unwrap().goal.unwrap();
        assert_eq!((goal.first_seed, goal.point(0, 0.5, None, None).unwrap().seed), (101, 101));
    }

    /// An envelope's goal ranges over p (linear unless told), a fit per alpha, lattice points
    /// with targets of sigma; p in base is the planner's to set.
    #[test]
    fn an_envelope_goal_ranges_over_p_per_alpha() {
        let spec = json!({
            "scene": "failure_envelope", "base": { "preset": "draft", "L": 16, "gd": 0.01 },
            "axes": { "alpha": [0.2, 0.4], "p": { "range": [0, 1] } },
            "goal": { "envelope.sin_phi": 0.02 }, "budget": { "core_hours": 1 },
        });
        let goal = expand(&spec, 10).unwrap().goal.unwrap();
        assert_eq!((goal.kind.axis, goal.kind.observable), ("p", "sigma"));
        assert_eq!(goal.range, Range { lo: 0.0, hi: 1.0, scale: Scale::Linear });
        assert_eq!((goal.group_alphas(), goal.targets, goal.replicas), (vec![0.2, 0.4], true, true));
        let p = goal.point(1, 0.5, Some(0.01), Some(2)).unwrap();
        assert_eq!((p.spec.alpha, p.spec.p, p.spec.gd, p.seed), (Some(0.4), Some(0.5), Some(0.01), 2));
        assert_eq!(goal.x_of(&p.spec), Some(0.5));
        let mut with_p = spec.clone();
        with_p["base"]["p"] = json!(0.5);
        assert_eq!(expand(&with_p, 10).unwrap_err().field, "base.p");
        let mut log = spec.clone();
        log["axes"]["p"]["scale"] = json!("log");
        let e = expand(&log, 10).unwrap_err();
        assert_eq!(e.field, "axes.p.range", "{e:?}");
        let mut wrong = spec;
        wrong["goal"] = json!({ "herschel_bulkley.sigma_c": "1%" });
        let e = expand(&wrong, 10).unwrap_err();
        assert_eq!(
            (e.field.as_str(), e.allowed.as_deref()),
            ("goal.herschel_bulkley.sigma_c", Some("one of: envelope.sin_phi"))
        );
    }

    /// Non-uniform yielding's crossing ranges over alpha: one group, seeds but no targets (its
    /// exponent takes none); a list of alphas is refused, as is a second axis.
    #[test]
    fn a_crossing_goal_ranges_over_alpha_in_one_group() {
        let spec = json!({
            "scene": "non_uniform_yielding", "base": { "preset": "draft", "L": 16, "window_strain": 1 },
            "axes": { "alpha": { "range": [0, 0.5] } },
            "goal": { "non_uniform.alpha_c": 0.02 }, "budget": { "core_hours": 1 },
        });
        let goal = expand(&spec, 10).unwrap().goal.unwrap();
        assert_eq!((goal.kind.axis, goal.group_alphas().len()), ("alpha", 1));
        assert_eq!((goal.targets, goal.replicas), (false, true));
        assert_eq!(goal.point(0, 0.3, None, None).unwrap().spec.alpha, Some(0.3));
        let mut list = spec.clone();
        list["axes"]["alpha"] = json!([0.1, 0.2]);
        assert_eq!(expand(&list, 10).unwrap_err().field, "axes.alpha");
        let mut more = spec;
        more["axes"]["gd"] = json!([0.1, 0.2]);
        let e = expand(&more, 10).unwrap_err();
        assert_eq!(e.field, "axes.gd");
        assert!(e.allowed.unwrap_or_default().contains("axis alpha"));
    }

    /// The annealed overshoot's mean takes alpha's values as a list, not a range: one group,
    /// seeds and no targets (the overshoot is one run's peak).
    #[test]
    fn an_annealed_overshoot_goal_lists_its_alphas() {
        let spec = json!({
            "scene": "annealed", "base": { "preset": "draft", "L": 16, "gd": 0.01, "prep_strain": 0.2,
              "anneal_time": 1, "load_strain": 0.3, "map_window": 0.05 },
            "axes": { "alpha": [0.4, 0, 0.2] },
            "goal": { "annealed.overshoot": 0.02 }, "budget": { "core_hours": 1 },
        });
        let goal = expand(&spec, 10).unwrap().goal.unwrap();
        assert_eq!((goal.values.clone(), goal.group_alphas().len()), (vec![0.0, 0.2, 0.4], 1));
        assert_eq!(goal.group_labels()[0].1, "overshoot (the α farthest from its goal)");
        assert_eq!((goal.targets, goal.replicas), (false, true));
        assert_eq!(goal.point(0, 0.2, None, Some(7)).unwrap().spec.alpha, Some(0.2));
        let mut range = spec.clone();
        range["axes"]["alpha"] = json!({ "range": [0, 0.4] });
        let e = expand(&range, 10).unwrap_err();
        assert_eq!(e.field, "axes.alpha");
        assert!(e.allowed.as_deref().unwrap_or_default().contains("a list of values"), "{e:?}");
        let mut none = spec;
        none["axes"] = json!({});
        assert_eq!(expand(&none, 10).unwrap_err().field, "axes.alpha");
    }

    /// The slip angle's slope ranges over alpha (negative values too): one group, seeds (a
    /// lattice) and no targets (`delta` is not a time average a target may name).
    #[test]
    fn a_slip_slope_goal_ranges_over_alpha_without_targets() {
        let spec = json!({
            "scene": "slip_orientation", "base": { "preset": "draft", "L": 32, "gd": 0.1 },
            "axes": { "alpha": { "range": [-0.4, 0.4] } },
            "goal": { "slip.slope": "5%" }, "budget": { "core_hours": 1 },
        });
        let goal = expand(&spec, 10).unwrap().goal.unwrap();
        assert_eq!((goal.kind.axis, goal.kind.observable), ("alpha", "delta"));
        assert_eq!(goal.range, Range { lo: -0.4, hi: 0.4, scale: Scale::Linear });
        assert_eq!((goal.group_alphas().len(), goal.targets, goal.replicas), (1, false, true));
    }

    /// A flow-curve goal runs as chains along its rate (`continue_along: "gd"`): a point after
    /// another names it as `start_from`, with the chained first run; chains along another axis,
    /// of a scene that cannot chain, or of a mean are refused naming `continue_along`.
    #[test]
    fn a_goal_sweep_runs_as_chains_along_its_axis_only() {
        let spec = json!({
            "scene": "flow_curve", "base": { "preset": "draft", "L": 16 },
            "axes": { "alpha": [0, 0.2], "gd": { "range": [0.05, 1] } }, "continue_along": "gd",
            "goal": { "herschel_bulkley.sigma_c": "1%" }, "budget": { "core_hours": 1 },
        });
        let goal = expand(&spec, 10).unwrap().goal.unwrap();
        assert!(goal.chained && goal.targets);
        let head = goal.point(0, 1.0, None, None).unwrap();
        assert_eq!((head.spec.start_from.as_ref(), head.spec.min_strain), (None, Some(20.0)));
        let identity = yieldsweep_core::snapshot::identity_of(&head.spec);
        let next = goal.point_after(0, 0.5, Some(0.01), None, &identity).unwrap();
        assert_eq!(next.spec.start_from.as_deref(), Some(identity.as_str()));
        assert_eq!((next.spec.gd, next.spec.min_strain), (Some(0.5), Some(5.0)), "a quarter of the first run");
        assert_ne!(next.key, goal.point(0, 0.5, Some(0.01), None).unwrap().key);
        // Not chained: the same points as before, keyed alike.
        let mut plain = spec.clone();
        plain.as_object_mut().unwrap().remove("continue_along");
        let plain = expand(&plain, 10).unwrap().goal.unwrap();
        assert!(!plain.chained);
        assert_eq!(plain.point(0, 1.0, None, None).unwrap().key, head.key);
        let refused = |edit: &dyn Fn(&mut Value)| {
            let mut s = spec.clone();
            edit(&mut s);
            let e = expand(&s, 10).unwrap_err();
            (e.field, e.reason, e.allowed.unwrap_or_default())
        };
        let (field, _, allowed) = refused(&|s| s["continue_along"] = json!("alpha"));
        assert_eq!(
            (field.as_str(), allowed.as_str()),
            ("continue_along", "\"continue_along\": \"gd\", or leave it out")
        );
        let (field, reason, _) = refused(&|s| {
            s["scene"] = json!("one_site_flow_curve");
            s["base"] = json!({ "preset": "draft" });
        });
        assert!(field == "continue_along" && reason.contains("continue from another"), "{field}: {reason}");
        let (field, _, _) = refused(&|s| s["base"]["start_from"] = json!("point 0123456789abcdef"));
        assert_eq!(field, "base.start_from");
        let mean = json!({
            "scene": "annealed", "base": { "preset": "draft", "L": 16, "gd": 0.01, "prep_strain": 0.2,
              "anneal_time": 1, "load_strain": 0.3, "map_window": 0.05 },
            "axes": { "alpha": [0, 0.2] }, "continue_along": "alpha",
            "goal": { "annealed.overshoot": 0.02 }, "budget": { "core_hours": 1 },
        });
        assert_eq!(expand(&mean, 10).unwrap_err().field, "continue_along");
    }

    #[test]
    fn refusals_name_the_field_and_what_is_allowed() {
        let refusal = |edit: &dyn Fn(&mut Value)| {
            let mut spec = one_site_goal();
            edit(&mut spec);
            let e = expand(&spec, 10).unwrap_err();
            (e.field, e.allowed.unwrap_or_default())
        };
        let (field, allowed) = refusal(&|s| s["goal"] = json!({ "envelope.sin_phi": 0.02 }));
        assert_eq!(field, "goal.envelope.sin_phi");
        assert!(allowed.contains("herschel_bulkley.sigma_c") && allowed.contains("herschel_bulkley.beta"), "{allowed}");
        let (field, allowed) = refusal(&|s| s["scene"] = json!("steady_state"));
        assert_eq!(field, "goal.herschel_bulkley.sigma_c");
        assert!(allowed.contains("flow_curve"), "{allowed}");
        assert_eq!(
            refusal(&|s| s["goal"] = json!({ "herschel_bulkley.sigma_c": "0%" })).0,
            "goal.herschel_bulkley.sigma_c"
        );
        assert_eq!(refusal(&|s| s.as_object_mut().unwrap().remove("budget").map(drop).unwrap()).0, "budget");
        assert_eq!(refusal(&|s| s["budget"] = json!({ "core_hours": -1 })).0, "budget.core_hours");
        assert_eq!(refusal(&|s| s["axes"]["gd"] = json!({ "range": [1, 0.01] })).0, "axes.gd.range");
        assert_eq!(refusal(&|s| s["axes"]["gd"] = json!({ "range": [0.01, 1e9] })).0, "axes.gd.range");
        assert_eq!(refusal(&|s| s["axes"]["gd"] = json!([0.1, 1])).0, "axes.gd");
        assert_eq!(refusal(&|s| s["axes"]["gd"] = json!({ "range": [0.01, 1], "scale": "cubic" })).0, "axes.gd.scale");
        assert_eq!(refusal(&|s| s["axes"]["k"] = json!([0.1])).0, "axes.k");
        assert_eq!(refusal(&|s| s["seeds"] = json!(2)).0, "seeds");
        assert_eq!(refusal(&|s| s["keep_state"] = json!(true)).0, "keep_state");
        let plain = json!({ "base": { "model": "one_site" }, "axes": { "gd": { "range": [0.01, 1] } } });
        assert_eq!(expand(&plain, 10).unwrap_err().field, "axes.gd.range");
    }
}
