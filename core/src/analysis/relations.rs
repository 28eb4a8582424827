//! The paper's relations, each judged once: functions over a sweep's measured numbers (replica
//! means from its results, or its fits) that return a [`Verdict`] with the numbers it rests on.
//! `yieldsweep-tools reproduce-paper` writes them into `docs/PAPER.md`; `core/tests/
//! paper_relations.rs` asserts them on short runs, with a margin of `sigmas` combined errors
//! where a sweep's verdict has none.
//!
//! The texts are those of `docs/PAPER.md`; numbers are written as C's `%g` writes them
//! ([`general`]).

use std::collections::BTreeMap;

use super::sweep::{FitRow, OrdF64, PAPER_PHI_PER_ALPHA};

/// A relation, what was measured for it, and whether it held.
#[derive(Debug, Clone, PartialEq)]
pub struct Verdict {
    pub relation: String,
    pub measured: String,
    pub held: bool,
}

/// A value with its error (0 when none was stated) at a parameter value `at` (alpha, or a rate).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measured {
    pub at: f64,
    pub value: f64,
    pub error: f64,
}

/// The points of one curve, at a fixed value `at` of the grouping parameter.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    pub at: f64,
    pub points: Vec<Measured>,
}

/// Which way a value must go as its parameter grows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Direction {
    Rises,
    Falls,
}

/// Each step of `points` (sorted by `at`) goes `direction` by more than `sigmas` times the two
/// errors combined in quadrature; `sigmas = 0` asks only for strict order.
fn monotone(points: &[Measured], direction: Direction, sigmas: f64) -> bool {
    points.windows(2).all(|w| {
        let step = match direction {
            Direction::Rises => w[1].value - w[0].value,
            Direction::Falls => w[0].value - w[1].value,
        };
        step > sigmas * w[0].error.hypot(w[1].error)
    })
}

/// `points` ordered by parameter (then value, for ties).
fn sorted(points: &[Measured]) -> Vec<Measured> {
    let mut p = points.to_vec();
    p.sort_by(|a, b| a.at.total_cmp(&b.at).then(a.value.total_cmp(&b.value)).then(a.error.total_cmp(&b.error)));
    p
}

/// `x` as C's `%.{digits}g` writes it (Python's `f"{x:.3g}"`): `digits` significant digits,
/// trailing zeros dropped, exponential form below 1e-4 and from `10^digits` up.
pub fn general(x: f64, digits: usize) -> String {
    if !x.is_finite() {
        return if x.is_nan() {
            "nan".into()
        } else if x > 0.0 {
            "inf".into()
        } else {
            "-inf".into()
        };
    }
    let digits = digits.max(1);
    let exp_form = format!("{:.*e}", digits - 1, x);
    let (mantissa, exponent) = exp_form.split_once('e').expect("exponential form");
    let exponent: i32 = exponent.parse().expect("exponent");
    let trim = |s: String| if s.contains('.') { s.trim_end_matches('0').trim_end_matches('.').to_string() } else { s };
    if (-4..digits as i32).contains(&exponent) {
        trim(format!("{:.*}", (digits as i32 - 1 - exponent) as usize, x))
    } else {
        let sign = if exponent < 0 { '-' } else { '+' };
        format!("{}e{sign}{:02}", trim(mantissa.to_string()), exponent.abs())
    }
}

/// `value ± error` at 3 and 2 significant digits (`n/a` for no value; the value alone for no error).
pub fn with_error(value: Option<f64>, error: Option<f64>) -> String {
    match (value, error) {
        (None, _) => "n/a".into(),
        (Some(v), None) => general(v, 3),
        (Some(v), Some(e)) => format!("{} ± {}", general(v, 3), general(e, 2)),
    }
}

/// Means over replicas of `(group, x, y)` triples: one series per group, one point per `x`
/// (the mean of its replicas, without error), both in ascending order.
pub fn replica_means(triples: impl IntoIterator<Item = (f64, f64, f64)>) -> Vec<Series> {
    let mut groups: BTreeMap<OrdF64, BTreeMap<OrdF64, Vec<f64>>> = BTreeMap::new();
    for (g, x, y) in triples {
        groups.entry(OrdF64(g)).or_default().entry(OrdF64(x)).or_default().push(y);
    }
    groups
        .into_iter()
        .map(|(g, xs)| Series {
            at: g.0,
            points: xs
                .into_iter()
                .map(|(x, ys)| Measured { at: x.0, value: ys.iter().sum::<f64>() / ys.len() as f64, error: 0.0 })
                .collect(),
        })
        .collect()
}

/// The fitted rows `fit`/`name` as measured values at their alpha, in order of alpha (rows
/// across alpha are left out).
pub fn fitted(fits: &[FitRow], fit: &str, name: &str) -> Vec<Measured> {
    let rows = fits.iter().filter(|f| f.fit == fit && f.name == name);
    sorted(
        &rows
            .filter_map(|f| f.alpha.map(|at| Measured { at, value: f.value, error: f.error.unwrap_or(0.0) }))
            .collect::<Vec<_>>(),
    )
}

/// The one fitted row `fit`/`name` (across alpha), if the sweep has it.
pub fn fitted_one<'a>(fits: &'a [FitRow], fit: &str, name: &str) -> Option<&'a FitRow> {
    fits.iter().find(|f| f.fit == fit && f.name == name)
}

fn verdict(relation: impl Into<String>, measured: impl Into<String>, held: bool) -> Verdict {
    Verdict { relation: relation.into(), measured: measured.into(), held }
}

/// `every series goes direction`, and the means of each series: `label=at: v, v, ...; ...`.
fn trend(series: &[Series], label: &str, direction: Direction, sigmas: f64) -> (bool, String) {
    let held = series.iter().all(|s| monotone(&sorted(&s.points), direction, sigmas));
    let text = series
        .iter()
        .map(|s| {
            let values: Vec<String> = sorted(&s.points).iter().map(|p| general(p.value, 3)).collect();
            format!("{label}={}: {}", general(s.at, 6), values.join(", "))
        })
        .collect::<Vec<_>>()
        .join("; ");
    (held, text)
}

/// Flow curves: `<e1>` rises with the rate at each alpha > 0 (`by_alpha`: series over gd).
pub fn e1_rises_with_rate(by_alpha: &[Series], sigmas: f64) -> Verdict {
    let (held, text) = trend(by_alpha, "alpha", Direction::Rises, sigmas);
    verdict("<e1> rises with gd for alpha > 0", text, held)
}

/// Flow curves: `<e1>` rises with alpha at each rate (`by_gd`: series over alpha).
pub fn e1_rises_with_alpha(by_gd: &[Series], sigmas: f64) -> Verdict {
    let (held, text) = trend(by_gd, "gd", Direction::Rises, sigmas);
    verdict("<e1> rises with alpha at fixed gd", text, held)
}

/// Largest `2 alpha^2 / B` (`alpha^2 max(U2) / B`) of the one-site model's weak coupling, over which
/// Fig. 2's "the volume is larger for larger values of alpha" holds: alpha <= 0.5 at B = 1.
pub const ONE_SITE_WEAK_COUPLING: f64 = 0.5;

/// One-site flow curves (Fig. 2): `<e1>` rises with alpha at each rate, over the weak coupling
/// (`by_gd` holds only alphas with `2 alpha^2 / B <= ONE_SITE_WEAK_COUPLING`). The coupling
/// enters the site's potential once e1 has relaxed only through `alpha^2 / B` (minimise
/// `B/2 e1^2 + (1 - tanh(alpha e1)) U2` over `y = alpha e1`), and flattens it: at `alpha^2 / B`
/// = 1/4 the barrier is 1.56 and the largest force 0.79 instead of 2 and 1, at 1 they are 0.97
/// and 0.53. The site then slips from low in its basin, where `U2` is small, so `<e1>` stops
/// rising: at gd = 0.01, B = 1 it is 0.101, 0.144, 0.143, 0.136, 0.117 at alpha = 0.25, 0.5,
/// 0.625, 0.75, 1, and at B = 4 it rises over the same alphas (0.028 ... 0.071). The model's, not
/// the solver's; the paper's Fig. 2 does not say which alphas it shows.
pub fn e1_rises_with_alpha_weakly_coupled(by_gd: &[Series], sigmas: f64) -> Verdict {
    let (held, text) = trend(by_gd, "gd", Direction::Rises, sigmas);
    verdict(
        "<e1> rises with alpha at fixed gd, for weak coupling 2 alpha^2 / B <= 1/2 (alpha <= 0.5 at B = 1)",
        text,
        held,
    )
}

/// Flow curves: the stress at each rate falls with alpha (`by_gd`: series over alpha).
pub fn sigma_falls_with_alpha(by_gd: &[Series], sigmas: f64) -> Verdict {
    let (held, text) = trend(by_gd, "gd", Direction::Falls, sigmas);
    verdict("sigma(gd) falls with alpha (curves shift left)", text, held)
}

/// Flow curves: the Herschel-Bulkley yield stress `sigma_c` (one fit per alpha) falls with alpha.
pub fn yield_stress_falls_with_alpha(fits: &[FitRow]) -> Verdict {
    let of = |name: &str| fits.iter().filter(|f| f.fit == "herschel_bulkley" && f.name == name).collect::<Vec<_>>();
    let (sigma_c, beta) = (of("sigma_c"), of("beta"));
    let text = sigma_c
        .iter()
        .zip(&beta)
        .map(|(s, b)| {
            format!(
                "alpha={}: sigma_c={}, beta={}",
                general(s.alpha.unwrap_or(f64::NAN), 6),
                with_error(Some(s.value), s.error),
                with_error(Some(b.value), b.error)
            )
        })
        .collect::<Vec<_>>()
        .join("; ");
    let falling = fitted(fits, "herschel_bulkley", "sigma_c");
    let held = !falling.is_empty() && monotone(&falling, Direction::Falls, 0.0);
    let text = if text.is_empty() { "no fit (too few points)".into() } else { text };
    verdict("Herschel-Bulkley fit per alpha; sigma_c falls with alpha", text, held)
}

/// Slip deviations `delta(alpha)` in degrees, as the slip relations write them.
fn slip_text(delta: &[Measured]) -> String {
    sorted(delta)
        .iter()
        .map(|p| format!("{}: {:.2}±{:.2}°", general(p.at, 6), p.value, p.error))
        .collect::<Vec<_>>()
        .join(", ")
}

fn is_zero(alpha: f64) -> bool {
    alpha.abs() < 1e-9
}

/// Slip lines at 45° without coupling: `|delta| < 2°` at alpha = 0 (`delta`: degrees by alpha).
pub fn slip_at_45_without_coupling(delta: &[Measured]) -> Verdict {
    let zero = sorted(delta).into_iter().find(|p| is_zero(p.at));
    let held = zero.is_some_and(|p| p.value.abs() < 2.0);
    verdict("theta = 45° at alpha = 0 (delta within ±2°)", slip_text(delta), held)
}

/// The slip deviation has the sign of alpha at every alpha != 0, by more than `sigmas` errors
/// (towards the compressed axis for alpha > 0).
pub fn slip_antisymmetric(delta: &[Measured], sigmas: f64) -> Verdict {
    let held = delta.iter().filter(|p| !is_zero(p.at)).all(|p| {
        if p.at > 0.0 {
            p.value > sigmas * p.error
        } else {
            p.value <= -sigmas * p.error
        }
    });
    verdict(
        "deviation antisymmetric in alpha, slip lines turn toward the compressed axis for alpha > 0",
        slip_text(delta),
        held,
    )
}

/// `|a - b|` within 3 times the larger of `error` and a tenth of `b`.
fn close(a: f64, error: f64, b: f64) -> bool {
    (a - b).abs() < 3.0 * error.max(0.1 * b)
}

/// The measured slope `d delta / d alpha` (degrees) against Karimi-Barrat with the paper's
/// `phi0 = 1.1 alpha`, to first order in alpha: `phi0 / 4`.
pub fn slip_slope_near_paper_karimi_barrat(slope: &FitRow) -> Verdict {
    let paper = 0.25 * PAPER_PHI_PER_ALPHA.to_degrees();
    verdict(
        "measured slope close to Karimi-Barrat with the paper's phi0 = 1.1 alpha",
        format!("slope {} vs {} deg per unit alpha", with_error(Some(slope.value), slope.error), general(paper, 3)),
        close(slope.value, slope.error.unwrap_or(0.0), paper),
    )
}

/// The friction angles the slip theories used, radians per unit alpha (`NaN` when not given).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrictionUsed {
    pub phi_per_alpha: f64,
    pub phi0_per_alpha: f64,
}

/// The measured slope is about half of Mohr-Coulomb's (ratio 0.3-0.7) and close to
/// Karimi-Barrat's, both with the friction angles measured by the sweep's siblings.
pub fn slip_slope_against_theories(
    slope: &FitRow,
    mohr_coulomb: &FitRow,
    karimi_barrat: &FitRow,
    used: FrictionUsed,
) -> Verdict {
    let ratio = slope.value / mohr_coulomb.value;
    verdict(
        "measured slope about half of Mohr-Coulomb and close to Karimi-Barrat, both with phi and phi0 measured here",
        format!(
            "slope {} deg per unit alpha; Mohr-Coulomb {}, Karimi-Barrat {} (phi = {} alpha, phi0 = {} alpha); ratio to MC {ratio:.2}",
            with_error(Some(slope.value), slope.error),
            general(mohr_coulomb.value, 3),
            general(karimi_barrat.value, 3),
            general(used.phi_per_alpha, 3),
            general(used.phi0_per_alpha, 3),
        ),
        0.3 < ratio && ratio < 0.7 && close(slope.value, slope.error.unwrap_or(0.0), karimi_barrat.value),
    )
}

/// `alpha=a: v±e, ...` with `decimals` decimals.
fn by_alpha_text(points: &[Measured], decimals: usize) -> String {
    points
        .iter()
        .map(|p| format!("alpha={}: {:.decimals$}±{:.decimals$}", general(p.at, 6), p.value, p.error))
        .collect::<Vec<_>>()
        .join(", ")
}

/// Failure envelope (`angle` phi) or local friction (phi0): the slope `sin(angle)` of
/// `Delta sigma_c(p)` grows with alpha, by more than `sigmas` errors a step.
pub fn friction_grows_with_alpha(angle: &str, sin_angle: &[Measured], sigmas: f64) -> Verdict {
    let points = sorted(sin_angle);
    verdict(
        format!("Delta sigma_c linear in p with slope sin({angle}) growing with alpha"),
        by_alpha_text(&points, 3),
        points.len() > 1 && monotone(&points, Direction::Rises, sigmas),
    )
}

/// The friction angle `angle` per unit alpha is the paper's 1.1 within `tolerance`.
pub fn friction_near_paper(angle: &str, per_alpha: f64, error: Option<f64>, tolerance: f64) -> Verdict {
    verdict(
        format!("{angle} ≈ 1.1 alpha (paper)"),
        format!("d{angle}/dalpha = {}", with_error(Some(per_alpha), error)),
        (per_alpha - PAPER_PHI_PER_ALPHA).abs() < tolerance,
    )
}

/// The non-uniformity measures of a sweep by alpha: frozen fraction and strain CV (for the
/// text), and the exponent `nu` of `CV(w) ~ w^-nu` over nested windows.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct NonUniformity {
    pub frozen_fraction: Vec<Measured>,
    pub strain_cv: Vec<Measured>,
    pub nu: Vec<Measured>,
}

impl NonUniformity {
    fn text(&self) -> String {
        let plain = |p: &[Measured]| {
            sorted(p).iter().map(|p| format!("{}: {:.3}", general(p.at, 6), p.value)).collect::<Vec<_>>().join(", ")
        };
        let nu: Vec<String> =
            sorted(&self.nu).iter().map(|p| format!("{}: {:.2}±{:.2}", general(p.at, 6), p.value, p.error)).collect();
        format!(
            "frozen fraction {}; strain CV {}; CV(w) ~ w^-nu over nested windows, nu {}",
            plain(&self.frozen_fraction),
            plain(&self.strain_cv),
            nu.join(", ")
        )
    }
}

/// Uniform flow at alpha <= 0.2 (`nu > 1/4`: the spread dies out with the window, towards 1/2)
/// and non-uniform at alpha >= 0.3 (`nu < 1/4`: it persists, towards 0).
pub fn uniform_below_non_uniform_above(m: &NonUniformity) -> Verdict {
    let low = m.nu.iter().filter(|p| p.at <= 0.2 + 1e-9).map(|p| p.value).reduce(f64::min);
    let high = m.nu.iter().filter(|p| p.at >= 0.3 - 1e-9).map(|p| p.value).reduce(f64::max);
    verdict(
        "uniform flow at alpha <~ 0.2, non-uniform at alpha >~ 0.3 (gd = 0.1): the strain spread dies out with the window (nu > 1/4) below, persists (nu < 1/4) above",
        m.text(),
        matches!((low, high), (Some(low), Some(high)) if low > 0.25 && 0.25 > high),
    )
}

/// Non-uniformity grows with alpha: `nu` falls, by more than `sigmas` errors a step.
pub fn non_uniformity_grows_with_alpha(m: &NonUniformity, sigmas: f64) -> Verdict {
    let nu = sorted(&m.nu);
    verdict(
        "non-uniformity grows with alpha (nu falls)",
        m.text(),
        nu.len() > 1 && monotone(&nu, Direction::Falls, sigmas),
    )
}

/// Annealed samples: every one overshoots (peak above the converged flow stress by more than 3
/// errors). `overshoot` holds, per alpha, the mean over the sweep's seeds and the error of that
/// mean (`analysis::sweep`'s replica means).
pub fn overshoot_in_every_sample(overshoot: &[Measured]) -> Verdict {
    let points = sorted(overshoot);
    verdict(
        "stress overshoot in every annealed sample (peak above the converged flow stress at the loading rate by more than 3 errors; mean ± error over seeds)",
        by_alpha_text(&points, 3),
        !points.is_empty() && points.iter().all(|p| p.value > 3.0 * p.error),
    )
}

/// Annealed samples: the overshoot grows with alpha, each step by more than `sigmas` combined
/// errors of the means over seeds.
pub fn overshoot_grows_with_alpha(overshoot: &[Measured], sigmas: f64) -> Verdict {
    let points = sorted(overshoot);
    verdict(
        format!("overshoot grows with alpha (each step by more than {} errors)", general(sigmas, 3)),
        by_alpha_text(&points, 3),
        points.len() > 1 && monotone(&points, Direction::Rises, sigmas),
    )
}

/// Annealed samples: the band width grows as `gamma^(1/2)` (exponent within 1/4 of it) at the
/// smallest alpha, and more slowly at the largest, by more than `sigmas` combined errors.
/// `measure` names the width the exponents were fitted to.
pub fn band_widens_diffusively_without_coupling(exponent: &[Measured], measure: &str, sigmas: f64) -> Verdict {
    let points = sorted(exponent);
    let held = match (points.first(), points.last()) {
        (Some(first), Some(last)) if points.len() > 1 => {
            (first.value - 0.5).abs() < 0.25 && first.value - last.value > sigmas * first.error.hypot(last.error)
        }
        _ => false,
    };
    verdict(
        format!("band widens ~ gamma^1/2 at alpha = 0, stays thin at alpha = 0.4 ({measure})"),
        by_alpha_text(&points, 2),
        held,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn general_writes_as_c_does() {
        let cases = [
            (0.0, 3, "0"),
            (0.10123, 3, "0.101"),
            (0.11, 3, "0.11"),
            (1.0, 6, "1"),
            (0.0215443469, 6, "0.0215443"),
            (-1.6710492423652892e-12, 3, "-1.67e-12"),
            (769.4, 3, "769"),
            (212.0, 2, "2.1e+02"),
            (0.0053, 2, "0.0053"),
            (0.00001234, 3, "1.23e-05"),
            (123456.0, 3, "1.23e+05"),
            (999.9, 3, "1e+03"),
            (f64::NAN, 3, "nan"),
        ];
        for (x, digits, want) in cases {
            assert_eq!(general(x, digits), want, "{x} at {digits} digits");
        }
    }

    fn at(points: &[(f64, f64, f64)]) -> Vec<Measured> {
        points.iter().map(|&(at, value, error)| Measured { at, value, error }).collect()
    }

    #[test]
    fn a_margin_of_errors_can_fail_what_order_alone_passes() {
        let series = [Series { at: 0.2, points: at(&[(0.01, 1.0, 0.1), (0.1, 1.2, 0.1)]) }];
        assert!(e1_rises_with_rate(&series, 0.0).held);
        assert!(!e1_rises_with_rate(&series, 2.0).held);
        assert_eq!(e1_rises_with_rate(&series, 0.0).measured, "alpha=0.2: 1, 1.2");
    }

    #[test]
    fn replicas_are_averaged_before_the_order_is_judged() {
        let means = replica_means([(0.1, 0.0, 3.0), (0.1, 0.0, 3.2), (0.1, 0.4, 2.9), (0.1, 0.4, 3.1)]);
        assert_eq!(means.len(), 1);
        assert_eq!(means[0].points.iter().map(|p| p.value).collect::<Vec<_>>(), [3.1, 3.0]);
        assert!(sigma_falls_with_alpha(&means, 0.0).held);
    }

    #[test]
    fn slip_relations_read_the_sign_of_the_deviation() {
        let delta = at(&[(-0.2, -2.85, 0.28), (0.0, -0.03, 0.25), (0.2, 2.65, 0.6)]);
        assert!(slip_at_45_without_coupling(&delta).held);
        assert!(slip_antisymmetric(&delta, 2.0).held);
        assert!(!slip_antisymmetric(&delta, 5.0).held);
        assert_eq!(slip_antisymmetric(&delta, 0.0).measured, "-0.2: -2.85±0.28°, 0: -0.03±0.25°, 0.2: 2.65±0.60°");
        assert!(!slip_at_45_without_coupling(&delta[2..]).held, "no alpha = 0: not shown");
    }

    #[test]
    fn non_uniformity_needs_both_sides_of_the_threshold() {
        let m = NonUniformity { nu: at(&[(0.1, 0.34, 0.0), (0.4, 0.19, 0.01)]), ..Default::default() };
        assert!(uniform_below_non_uniform_above(&m).held);
        let only_low = NonUniformity { nu: m.nu[..1].to_vec(), ..Default::default() };
        assert!(!uniform_below_non_uniform_above(&only_low).held);
        assert!(non_uniformity_grows_with_alpha(&m, 5.0).held);
    }
}
