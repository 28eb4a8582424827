//! A goal sweep's spec: the goal, the budget and the range of `gd`, checked whole; and each point
//! the planner asks for, made by the ordinary expansion of the spec with that one rate (and its
//! target and seed), so a round's points are validated and keyed like any sweep's.

use serde_json::{json, Value};

use super::*;

/// What a goal sweep needs to plan its rounds: checked at submission and again from the stored
/// spec whenever a round is planned.
#[derive(Debug, Clone, PartialEq)]
pub struct GoalSweep {
    /// The goal's name as written (`herschel_bulkley.sigma_c`).
    pub name: String,
    pub goal: Goal,
    pub range: Range,
    pub budget_core_hours: f64,
    /// The seed of the first point at each rate (`base.seed`, 1 by default); more points at a
    /// rate take the seeds after it, so goal sweeps that differ only in it share no point.
    pub first_seed: u64,
    /// Whether its points take a per-point `target` (lattice points; one-site spans are fixed).
    pub targets: bool,
    /// One group per value of the alpha axis (one without it), each with its fit and goal: the
    /// alpha axis's values, and each group's alpha as its points have it.
    groups: Vec<(Option<Value>, f64)>,
    /// The spec without its goal, budget, range and alpha axis.
    template: Value,
}

fn goal_names() -> String {
    planner::GOALS.iter().map(|(scene, goals)| format!("{scene}: {}", goals.join(", "))).collect::<Vec<_>>().join("; ")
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
        let parameter = Parameter::of(name).expect("every goal a scene serves names a parameter");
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
        if parsed.continue_along.is_some() {
            return Err(SpecError::new("continue_along", "a goal sweep does not run as chains (yet)")
                .allowed("leave continue_along out of a goal sweep"));
        }
        for (set, what) in [(parsed.base.target.is_some(), "target"), (parsed.base.gd.is_some(), "gd")] {
            if set {
                return Err(planner_sets(&format!("base.{what}"), &format!("each point's {what}")));
            }
        }
        let range_allowed = "{\"range\": [lo, hi], \"scale\": \"log\" or \"linear\"} with 0 < lo < hi";
        let mut range = None;
        let mut alphas = vec![None];
        for (field, axis_spec) in &parsed.axes {
            match (field.as_str(), axis_spec) {
                ("gd", AxisSpec::Range(lo, hi, scale)) => {
                    if !(lo.is_finite() && hi.is_finite() && 0.0 < *lo && lo < hi) {
                        return Err(SpecError::new("axes.gd.range", format!("[{lo}, {hi}] is not a range of rates"))
                            .allowed(range_allowed));
                    }
                    range = Some(Range { lo: *lo, hi: *hi, scale: *scale });
                }
                ("gd", _) => {
                    return Err(SpecError::new(
                        "axes.gd",
                        "a goal sweep's planner chooses the rates: give their range",
                    )
                    .allowed(range_allowed));
                }
                (_, AxisSpec::Range(..)) => {
                    return Err(SpecError::new(
                        format!("axes.{field}.range"),
                        "only gd takes a range (the rates the planner chooses)",
                    )
                    .allowed("a range on axes.gd"));
                }
                ("alpha", spec) => alphas = axis("alpha", spec, usize::MAX)?.values.into_iter().map(Some).collect(),
                _ => {
                    return Err(SpecError::new(
                        format!("axes.{field}"),
                        "a goal sweep varies only alpha (a fit per alpha) and gd (the range)",
                    )
                    .allowed("axes alpha and gd; other fields in base"));
                }
            }
        }
        let range = range.ok_or_else(|| {
            SpecError::new("axes.gd", "a goal sweep needs the range of rates its planner chooses from")
                .allowed(range_allowed)
        })?;
        let mut template = spec.clone();
        let object = template.as_object_mut().expect("a sweep spec is an object");
        object.remove("goal");
        object.remove("budget");
        if let Some(Value::Object(axes)) = object.get_mut("axes") {
            axes.remove("gd");
            axes.remove("alpha");
        }
        let mut sweep = GoalSweep {
            name: name.clone(),
            goal: Goal { parameter, tolerance },
            range,
            budget_core_hours: budget,
            first_seed: parsed.base.seed.unwrap_or(1),
            targets: false,
            groups: Vec::new(),
            template,
        };
        // Each group's points at both ends of the range must be points the core accepts.
        for alpha in alphas {
            let mut group_alpha = 0.0;
            for gd in [range.lo, range.hi] {
                let point = sweep.make(alpha.as_ref(), gd, None, None).map_err(|e| {
                    if e.field.starts_with("axes.gd") {
                        SpecError::new("axes.gd.range", format!("gd = {gd}: {}", e.reason))
                            .allowed(e.allowed.unwrap_or_default())
                    } else {
                        e
                    }
                })?;
                sweep.targets = point.spec.model == Some(ModelKind::Lattice);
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

    /// The point of group `group` at rate `gd`, with a per-point target of sigma (an absolute
    /// error) and a seed when given.
    pub fn point(
        &self,
        group: usize,
        gd: f64,
        target: Option<f64>,
        seed: Option<u64>,
    ) -> Result<PlannedPoint, SpecError> {
        self.make(self.groups[group].0.as_ref(), gd, target, seed)
    }

    fn make(
        &self,
        alpha: Option<&Value>,
        gd: f64,
        target: Option<f64>,
        seed: Option<u64>,
    ) -> Result<PlannedPoint, SpecError> {
        let mut spec = self.template.clone();
        let object = spec.as_object_mut().expect("a sweep spec is an object");
        let axes = object.entry("axes").or_insert_with(|| json!({}));
        axes["gd"] = json!([gd]);
        if let Some(alpha) = alpha {
            axes["alpha"] = json!([alpha]);
        }
        let base = object.entry("base").or_insert_with(|| json!({}));
        if let Some(target) = target {
            base["target"] = json!({ "sigma": target });
        }
        if let Some(seed) = seed {
            base["seed"] = json!(seed);
        }
        let mut sweep = expand(&spec, 1)?;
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
        let (field, allowed) = refusal(&|s| s["scene"] = json!("annealed"));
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
