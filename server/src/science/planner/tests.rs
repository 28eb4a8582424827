//! The planner on a synthetic flow curve with a known answer: `sigma = 3.4 + gd^(1/2.2)` with
//! errors that shrink as a point's cost grows, as a time average's do (variance x cost fixed per
//! rate, and a slow rate costs more per unit of strain).

use super::*;

const SIGMA_C: f64 = 3.4;
const BETA: f64 = 2.2;

fn truth() -> Curve {
    Curve::from_fit(SIGMA_C, BETA, 1.0)
}

/// Core-seconds of a point at `gd` run to error `e` of sigma: the averaging `K / (gd e^2)` over
/// a transient `T / gd`, the lattice's scaling (`docs/CONTINUATION.md`: cost grows as 1/gd).
const K: f64 = 1e-4;
const T: f64 = 0.3;
/// The error of a point without a target of its own (the initial design's).
const LOOSE: f64 = 0.02;

fn cost(gd: f64, target: Option<f64>) -> f64 {
    let e = target.unwrap_or(LOOSE);
    T / gd + K / (gd * e * e)
}

/// A deterministic standard normal stream (splitmix64 and Box-Muller), so the test needs no
/// random-number crate.
pub(super) struct Normal(pub(super) u64);

impl Normal {
    fn uniform(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
    pub(super) fn next(&mut self) -> f64 {
        let u = 1.0 - self.uniform();
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * self.uniform()).cos()
    }
}

fn settings(cost: &dyn Fn(f64, Option<f64>) -> f64) -> Levers<'_> {
    Levers {
        range: Range { lo: 0.003, hi: 1.0, scale: Scale::Log },
        axis: "gd",
        targets: true,
        replicas: true,
        initial_points: 5,
        max_per_round: 4,
        cost,
    }
}

fn sigma_c_to(percent: f64) -> Goal {
    Goal { parameter: Parameter::SigmaC, tolerance: Tolerance::Relative(percent / 100.0) }
}

/// What a goal sweep did: why it stopped, the standing then, rounds and core-seconds spent.
struct Run {
    stop: Stop,
    standing: Standing,
    rounds: usize,
    seconds: f64,
}

/// Runs rounds against the synthetic curve until the planner stops.
fn run(goal: &Goal, budget: f64, seed: u64) -> Run {
    run_to_floor(goal, budget, seed, 0.0, &mut |_| {})
}

/// Rounds of the planner on `settings` until it stops, each pick landing as `land` makes it
/// (from the pick and the noise); `saw` sees each round's picks with the points done before it.
fn rounds(
    goal: &Goal,
    settings: &Levers,
    budget: f64,
    seed: u64,
    land: &mut dyn FnMut(&Pick, &mut Normal) -> Observation,
    saw: &mut dyn FnMut(&[Pick], &[Observation]),
) -> Run {
    let mut noise = Normal(seed);
    let mut done: Vec<Observation> = Vec::new();
    let mut rounds = 0;
    loop {
        let spent: f64 = done.iter().map(|o| o.seconds).sum();
        let (standing, decision) = plan_group(goal, settings, &done, budget - spent);
        match decision {
            Plan::Stop(stop) => return Run { stop, standing, rounds, seconds: spent },
            Plan::Round(points) => {
                rounds += 1;
                assert!(rounds < 60, "the planner never stops");
                saw(&points, &done);
                for p in &points {
                    let o = land(p, &mut noise);
                    done.push(o);
                }
            }
        }
    }
}

/// [`run`] where no point's error goes below `floor` whatever its target (its strain budget
/// stops it there, at the cost of that floor); `saw` sees each round's picks once a point
/// has stopped at its budget.
fn run_to_floor(goal: &Goal, budget: f64, seed: u64, floor: f64, saw: &mut dyn FnMut(&[Pick])) -> Run {
    let mut land = |p: &Pick, noise: &mut Normal| {
        let asked = p.target.unwrap_or(LOOSE);
        let err = asked.max(floor);
        let sigma = truth().sigma(p.x) + err * noise.next();
        let (seconds, window) = (cost(p.x, Some(err)), Some(K / (err * err)));
        Observation { x: p.x, y: sigma, err, seconds, target: p.target, at_budget: asked < floor, window }
    };
    let mut seen = |points: &[Pick], done: &[Observation]| {
        if done.iter().any(|o| o.at_budget) {
            saw(points);
        }
    };
    rounds(goal, &settings(&cost), budget, seed, &mut land, &mut seen)
}

/// Repeats of a uniform grid (or of a goal sweep) the comparison runs.
const REPEATS: u64 = 10;

/// The cheapest uniform grid that reaches `bound`, as a user finds it by trying grids: `count`
/// rates spaced over the range, all at one error, whose fit's *stated* error is within `bound`
/// in at least 9 of 10 noisy repeats (as a goal sweep's is every time: it runs until it is).
/// The candidates are ordered by cost, so the first that passes is the cheapest.
fn cheapest_uniform(bound: f64) -> (f64, usize, f64) {
    let range = settings(&cost).range;
    let mut grids: Vec<(f64, usize, f64)> = (4..=30)
        .flat_map(|count| (0..=80).map(move |step| (count, 1e-3 * 10f64.powf(step as f64 / 40.0))))
        .map(|(count, e)| (range.grid(count).iter().map(|&gd| cost(gd, Some(e))).sum(), count, e))
        .collect();
    grids.sort_by(|a, b| a.0.total_cmp(&b.0));
    let passes = |count: usize, e: f64| {
        let met = (1..=REPEATS)
            .filter(|&seed| {
                let mut noise = Normal(1000 + seed);
                let obs: Vec<Observation> = range
                    .grid(count)
                    .into_iter()
                    .map(|gd| Observation {
                        x: gd,
                        y: truth().sigma(gd) + e * noise.next(),
                        err: e,
                        seconds: 0.0,
                        target: Some(e),
                        at_budget: false,
                        window: Some(K / (e * e)),
                    })
                    .collect();
                fit::herschel_bulkley(&fit_data(&obs)).is_some_and(|hb| hb.sigma_c_err <= bound)
            })
            .count();
        met as u64 * 10 >= REPEATS * 9
    };
    grids.into_iter().find(|&(_, count, e)| passes(count, e)).expect("some grid reaches the goal")
}

/// Over ten repeats, the goal is met each time, its answer within three stated errors of the
/// truth, at a mean cost below the cheapest uniform grid that reaches the same error.
#[test]
fn a_sigma_c_goal_is_met_for_less_than_the_cheapest_uniform_grid() {
    let goal = sigma_c_to(0.5);
    let bound = 0.005 * SIGMA_C;
    let (uniform, count, e) = cheapest_uniform(bound);
    let mut costs = Vec::new();
    for seed in 1..=REPEATS {
        let r = run(&goal, 1e9, seed);
        assert_eq!(r.stop, Stop::Met, "seed {seed}: {:?}", r.standing);
        let (value, error) = (r.standing.value.unwrap(), r.standing.error.unwrap());
        assert!(error <= r.standing.bound.unwrap());
        assert!((value - SIGMA_C).abs() < 3.0 * error, "seed {seed}: {value} ± {error}");
        eprintln!("seed {seed}: {} rounds, {:.0} core-s, sigma_c {value:.4} ± {error:.4}", r.rounds, r.seconds);
        costs.push(r.seconds);
    }
    let mean = costs.iter().sum::<f64>() / costs.len() as f64;
    eprintln!(
        "measured: goal sweep {mean:.0} core-s on average against the cheapest uniform grid {uniform:.0} core-s \
         ({count} rates at error {e:.2e}): {:.2}x cheaper",
        uniform / mean
    );
    assert!(mean * 1.3 < uniform, "goal {mean:.0} core-s, uniform {uniform:.0} core-s");
}

/// Points whose runs stop at a strain budget reach no error below it (draft lattice points at
/// L = 32 stopped at 40 strain with errors of 0.01-0.05 when asked for 0.001; docs/ADAPTIVE.md):
/// once a point has stopped at its budget, the planner asks for no target below what such points
/// reached, and the goal is still met.
#[test]
fn a_target_below_what_the_points_reach_is_not_asked_for() {
    const FLOOR: f64 = 0.012;
    for seed in 1..=REPEATS {
        let mut lowest = f64::INFINITY;
        let r = run_to_floor(&sigma_c_to(0.5), 1e9, seed, FLOOR, &mut |round| {
            lowest = round.iter().filter_map(|p| p.target).fold(lowest, f64::min);
        });
        assert_eq!(r.stop, Stop::Met, "seed {seed}: {:?}", r.standing);
        assert!(lowest >= FLOOR, "seed {seed}: asked for {lowest:.2e} below the floor {FLOOR}");
        eprintln!("floor {FLOOR}, seed {seed}: {} rounds, {:.0} core-s", r.rounds, r.seconds);
    }
}

#[test]
fn a_goal_out_of_the_budgets_reach_stops_saying_budget() {
    let r = run(&sigma_c_to(0.05), 600.0, 3);
    assert_eq!(r.stop, Stop::Budget, "{:?}", r.standing);
    assert!(r.seconds <= 600.0, "spent {} of 600 core-s", r.seconds);
    assert!(r.standing.error.unwrap() > r.standing.bound.unwrap());
}

#[test]
fn a_budget_too_small_for_the_initial_design_stops_before_it() {
    let r = run(&sigma_c_to(0.5), 10.0, 1);
    assert_eq!((r.stop, r.rounds, r.seconds), (Stop::Budget, 0, 0.0));
}

/// The planner's variance of a fit's design is the core fit's own stated error squared.
#[test]
fn the_design_variance_is_the_core_fits_stated_error() {
    let mut noise = Normal(9);
    let obs: Vec<Observation> = Range { lo: 0.003, hi: 1.0, scale: Scale::Log }
        .grid(6)
        .into_iter()
        .map(|gd| Observation {
            x: gd,
            y: truth().sigma(gd) + 0.01 * noise.next(),
            err: 0.01,
            seconds: 1.0,
            target: None,
            at_budget: false,
            window: None,
        })
        .collect();
    let hb = fit::herschel_bulkley(&fit_data(&obs)).unwrap();
    let curve = Curve::from_fit(hb.sigma_c, hb.beta, hb.a);
    let scale = hb.chi2_dof.max(1.0);
    let design: Vec<(f64, f64)> = obs.iter().map(|o| (o.x, o.err * o.err * scale)).collect();
    for (parameter, stated) in [(Parameter::SigmaC, hb.sigma_c_err), (Parameter::Beta, hb.beta_err)] {
        let info = Information::new(curve, parameter.gradient(&curve), &design).unwrap();
        assert!((info.variance().sqrt() / stated - 1.0).abs() < 1e-6, "{parameter:?}: {} {stated}", info.variance());
    }
}

#[test]
fn the_points_at_one_rate_combine_by_inverse_variance() {
    let o = |target: Option<f64>, sigma: f64, err: f64| Observation {
        x: 0.1,
        y: sigma,
        err,
        seconds: 1.0,
        target,
        at_budget: false,
        window: None,
    };
    let data = fit_data(&[o(None, 4.0, 0.02), o(Some(0.01), 3.9, 0.01)]);
    assert_eq!(data.len(), 1);
    // Weights 2500 and 10000.
    assert!((data[0].y - (4.0 * 0.2 + 3.9 * 0.8)).abs() < 1e-12, "{:?}", data[0]);
    assert!((data[0].err.unwrap() - 12500f64.sqrt().recip()).abs() < 1e-12);
}

#[test]
fn every_goal_has_a_kind_and_a_name_once() {
    for (_, goals) in GOALS {
        assert!(goals.iter().all(|g| kind::Kind::of(g).is_some()), "{goals:?}");
    }
    assert!(goals_of("steady_state").is_empty());
    assert_eq!(goal_names().len(), 7);
    assert!(goals_by_scene().contains("non_uniform_yielding: non_uniform.alpha_c"));
}

/// A goal sweep on a flow curve like the draft lattice's at L = 16, alpha = 0 (`sigma_c` 3.61,
/// `beta` 2.43, `sigma(1)` 4.55, gd in [0.05, 1]) whose points state noisy errors: each point's
/// sigma scatters by `ratio` times its true error, and it states that error times
/// `sqrt(chi2_k / k)` (`k` = 2: the logarithm of the error scatters by about 1, as on the lattice).
/// Its window is the one that true error needs.
fn run_noisy(goal: &Goal, seed: u64, ratio: f64, k: usize) -> Run {
    let curve = Curve::from_fit(3.61, 2.43, 0.94f64.powf(-2.43));
    let mut settings = settings(&cost);
    settings.range.lo = 0.05;
    let mut land = |p: &Pick, noise: &mut Normal| {
        let e = p.target.unwrap_or(LOOSE);
        let sigma = curve.sigma(p.x) + ratio * e * noise.next();
        let chi2: f64 = (0..k).map(|_| noise.next().powi(2)).sum();
        let err = e * (chi2 / k as f64).sqrt();
        let (seconds, window) = (cost(p.x, Some(e)), Some(K / (e * e)));
        Observation { x: p.x, y: sigma, err, seconds, target: p.target, at_budget: false, window }
    };
    rounds(goal, &settings, 1e9, seed, &mut land, &mut |_, _| {})
}

/// Over 300 repeats of [`run_noisy`] with honest errors (and with errors that state 1/0.7 of the
/// scatter, as lattice points lean): the spread of the answers against their mean stated error
/// lies in 0.8-1.25, and the truth lies within two stated errors in at least 90 % of repeats.
/// Before the errors were calibrated (`calibrate`), with `k = 4` the ratios were 1.50 and 1.16,
/// the truth within two errors in 82 % and 92 %.
#[test]
fn the_stated_error_is_honest_when_point_errors_are_noisy() {
    const SIGMA_C: f64 = 3.61;
    const REPEATS: u64 = 300;
    for ratio in [1.0, 0.7] {
        let (mut values, mut errors, mut within) = (Vec::new(), Vec::new(), 0);
        for seed in 1..=REPEATS {
            let r = run_noisy(&sigma_c_to(1.0), 7000 + seed, ratio, 2);
            assert_eq!(r.stop, Stop::Met, "seed {seed}: {:?}", r.standing);
            let (v, e) = (r.standing.value.unwrap(), r.standing.error.unwrap());
            within += usize::from((v - SIGMA_C).abs() < 2.0 * e);
            values.push(v);
            errors.push(e);
        }
        let n = REPEATS as f64;
        let mean = values.iter().sum::<f64>() / n;
        let spread = (values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
        let stated = errors.iter().sum::<f64>() / n;
        eprintln!(
            "measured: scatter {ratio} x the true error, point errors noisy (k = 2): spread / stated {:.3}, \
             truth within 2 stated errors {within} of {REPEATS}, bias {:+.2} stated errors",
            spread / stated,
            (mean - SIGMA_C) / stated
        );
        assert!((0.8..=1.25).contains(&(spread / stated)), "{}", spread / stated);
        assert!(within as f64 >= 0.9 * n, "{within} of {REPEATS}");
    }
}
