//! Sweep-level fits (issue: scenes): from the done points of a sweep, the relation each scene
//! exists to show, with uncertainties, as flat rows a server can serve as JSON or CSV.
//!
//! | scene | fit |
//! |---|---|
//! | flow curves | Herschel-Bulkley `gd = A (sigma - sigma_c)^beta` per alpha |
//! | slip orientation | `delta(alpha)` slope, beside Mohr-Coulomb `phi/2` and Karimi-Barrat `pi/4 - acos(sin(phi0)/2)/2` |
//! | failure envelope, local friction | `sigma_c(p)` slope `sin phi` (or `sin phi0`) per alpha, and `phi(alpha)` slope |
//! | non-uniform yielding | frozen fraction, strain spread against alpha |
//! | annealed | overshoot (over the converged flow stress at the loading rate), band-width exponents and jumps while annealing against alpha, means over seeds |

use std::collections::BTreeMap;

use super::fit::{self, Datum};
use crate::outcome::Scalar;
use crate::spec::{PointSpec, SceneKind};

/// One done point: its normalized spec and its scalars.
#[derive(Debug, Clone, Copy)]
pub struct PointRow<'a> {
    pub spec: &'a PointSpec,
    pub scalars: &'a [Scalar],
}

/// One fitted or derived number.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct FitRow {
    /// What was fitted (`herschel_bulkley`, `envelope`, `slip_slope`, `theory_mohr_coulomb`...).
    pub fit: String,
    /// The value of alpha the row is about (`None` for rows across alpha).
    pub alpha: Option<f64>,
    pub name: String,
    pub value: f64,
    pub error: Option<f64>,
    /// Points that entered the fit.
    pub points: usize,
}

/// Friction angles measured elsewhere (radians per unit alpha), for the slip-angle theories;
/// `None` falls back to the paper's `phi = phi0 = 1.1 alpha`.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Friction {
    pub phi_per_alpha: Option<f64>,
    pub phi0_per_alpha: Option<f64>,
}

/// The paper's `phi ~ phi0 ~ 1.1 alpha`.
pub const PAPER_PHI_PER_ALPHA: f64 = 1.1;

fn value_of(scalars: &[Scalar], name: &str) -> Option<(f64, Option<f64>)> {
    scalars.iter().find(|s| s.name == name).map(|s| (s.value, s.error))
}

/// Values (with errors) of the replicas at each `x`.
type Replicas = BTreeMap<OrdF64, Vec<(f64, Option<f64>)>>;

/// The one rule for "the same alpha", in the sweep fits and the figures alike: alphas that agree
/// to 1e-9 are one coupling (a grid value and its float-rounded copy group together).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct AlphaKey(i64);

impl AlphaKey {
    pub fn of(alpha: f64) -> Self {
        Self((alpha * 1e9).round() as i64)
    }
    /// The alpha of the group, rounded to 1e-9 (for its name in a legend).
    pub fn alpha(self) -> f64 {
        self.0 as f64 / 1e9
    }
}

/// `items` grouped by their alpha under [`AlphaKey`], in increasing alpha; each group is named by
/// its first item's alpha and keeps the items' order.
pub fn group_by_alpha<T>(items: impl IntoIterator<Item = T>, alpha: impl Fn(&T) -> f64) -> Vec<(f64, Vec<T>)> {
    let mut groups: BTreeMap<AlphaKey, (f64, Vec<T>)> = BTreeMap::new();
    for item in items {
        let a = alpha(&item);
        groups.entry(AlphaKey::of(a)).or_insert_with(|| (a, Vec::new())).1.push(item);
    }
    groups.into_values().collect()
}

/// Averages replicas (points with the same `alpha` and `x`) into one datum each: the mean, with
/// the larger of two errors of it, the standard error across replicas (when there are several)
/// and the replicas' own errors combined, `sqrt(sum err_i^2) / n` (when every one has one).
///
/// Both estimate the same number, but the spread of a few replicas is itself very uncertain:
/// two replicas that happen to agree give an error near zero, and a weighted fit would then
/// follow that one datum. A stated error is an independent measurement of the same noise (the
/// block-averaged error of each run's time average), so it is never thrown away; the spread in
/// turn catches what one run's error cannot see, such as the variation between disorder
/// realisations.
fn by_alpha(rows: &[PointRow], x_of: impl Fn(&PointSpec) -> Option<f64>, y: &str) -> Vec<(f64, Vec<Datum>)> {
    let measured =
        rows.iter().filter_map(|r| Some((r.spec.alpha.unwrap_or(0.0), x_of(r.spec)?, value_of(r.scalars, y)?)));
    group_by_alpha(measured, |m| m.0)
        .into_iter()
        .map(|(a, group)| {
            let mut xs: Replicas = BTreeMap::new();
            for (_, x, v) in group {
                xs.entry(OrdF64(x)).or_default().push(v);
            }
            let data = xs
                .into_iter()
                .map(|(x, vs)| {
                    let n = vs.len() as f64;
                    let mean = vs.iter().map(|v| v.0).sum::<f64>() / n;
                    let spread = (vs.len() > 1)
                        .then(|| (vs.iter().map(|v| (v.0 - mean).powi(2)).sum::<f64>() / (n - 1.0) / n).sqrt());
                    let stated = vs.iter().map(|v| v.1.map(|e| e * e)).sum::<Option<f64>>().map(|s| s.sqrt() / n);
                    let err = match (spread, stated) {
                        (Some(a), Some(b)) => Some(a.max(b)),
                        (a, b) => a.or(b),
                    };
                    Datum { x: x.0, y: mean, err }
                })
                .collect();
            (a, data)
        })
        .collect()
}

/// `f64` with a total order, for grouping by parameter values other than alpha.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct OrdF64(pub(super) f64);
impl Eq for OrdF64 {}
impl PartialOrd for OrdF64 {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for OrdF64 {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        self.0.total_cmp(&other.0)
    }
}

fn row(fit: &str, alpha: Option<f64>, name: &str, value: f64, error: Option<f64>, points: usize) -> FitRow {
    FitRow { fit: fit.into(), alpha, name: name.into(), value, error, points }
}

/// Karimi-Barrat deviation `pi/4 - acos(sin(phi0)/2)/2`, degrees.
pub fn karimi_barrat_delta_deg(phi0: f64) -> f64 {
    (std::f64::consts::FRAC_PI_4 - 0.5 * (0.5 * phi0.sin()).acos()).to_degrees()
}

/// Mohr-Coulomb deviation `phi / 2`, degrees.
pub fn mohr_coulomb_delta_deg(phi: f64) -> f64 {
    (0.5 * phi).to_degrees()
}

/// The fits of `scene` over `rows` (done points only).
pub fn sweep_fits(scene: SceneKind, rows: &[PointRow], friction: Friction) -> Vec<FitRow> {
    let mut out = Vec::new();
    match scene {
        SceneKind::OneSiteFlowCurve | SceneKind::FlowCurve | SceneKind::SteadyState => {
            for (alpha, data) in by_alpha(rows, |s| s.gd, "sigma") {
                if let Some(hb) = fit::herschel_bulkley(&data) {
                    let a = Some(alpha);
                    out.push(row("herschel_bulkley", a, "sigma_c", hb.sigma_c, Some(hb.sigma_c_err), data.len()));
                    out.push(row("herschel_bulkley", a, "beta", hb.beta, Some(hb.beta_err), data.len()));
                    out.push(row("herschel_bulkley", a, "A", hb.a, Some(hb.a_err), data.len()));
                    out.push(row("herschel_bulkley", a, "corr_sigma_c_beta", hb.corr_sigma_c_beta, None, data.len()));
                    out.push(row("herschel_bulkley", a, "chi2_dof", hb.chi2_dof, None, data.len()));
                }
            }
        }
        SceneKind::SlipOrientation => {
            let data: Vec<Datum> = by_alpha(rows, |_| Some(0.0), "delta")
                .into_iter()
                .flat_map(|(a, d)| d.into_iter().map(move |d| Datum { x: a, ..d }))
                .collect();
            for d in &data {
                out.push(row("slip_angle", Some(d.x), "delta_deg", d.y, d.err, 1));
            }
            if let Some(l) = fit::line(&data) {
                out.push(row("slip_slope", None, "ddelta_dalpha_deg", l.slope, Some(l.slope_err), data.len()));
                out.push(row(
                    "slip_slope",
                    None,
                    "delta_at_alpha0_deg",
                    l.intercept,
                    Some(l.intercept_err),
                    data.len(),
                ));
                out.push(row("slip_slope", None, "corr_slope_intercept", l.correlation(), None, data.len()));
            }
            let phi = friction.phi_per_alpha.unwrap_or(PAPER_PHI_PER_ALPHA);
            let phi0 = friction.phi0_per_alpha.unwrap_or(PAPER_PHI_PER_ALPHA);
            for d in &data {
                let a = Some(d.x);
                out.push(row("theory_mohr_coulomb", a, "delta_deg", mohr_coulomb_delta_deg(phi * d.x), None, 0));
                out.push(row("theory_karimi_barrat", a, "delta_deg", karimi_barrat_delta_deg(phi0 * d.x), None, 0));
            }
            out.push(row("theory_mohr_coulomb", None, "ddelta_dalpha_deg", mohr_coulomb_delta_deg(phi), None, 0));
            out.push(row("theory_karimi_barrat", None, "ddelta_dalpha_deg", 0.25 * phi0.to_degrees(), None, 0));
            out.push(row("friction_used", None, "phi_per_alpha", phi, None, 0));
            out.push(row("friction_used", None, "phi0_per_alpha", phi0, None, 0));
        }
        SceneKind::FailureEnvelope | SceneKind::LocalFriction => {
            let (fit_name, angle) =
                if scene == SceneKind::FailureEnvelope { ("envelope", "phi") } else { ("local_friction", "phi0") };
            let mut angles = Vec::new();
            for (alpha, data) in by_alpha(rows, |s| s.p, "sigma") {
                let Some(l) = fit::line(&data) else { continue };
                let a = Some(alpha);
                out.push(row(fit_name, a, "sigma_c0", l.intercept, Some(l.intercept_err), data.len()));
                out.push(row(fit_name, a, "sin_phi", l.slope, Some(l.slope_err), data.len()));
                out.push(row(fit_name, a, "corr_slope_intercept", l.correlation(), None, data.len()));
                if l.slope.abs() < 1.0 {
                    let phi = l.slope.asin();
                    // The delta method through d asin(s) / ds; `phi` is a function of the slope
                    // alone, so it inherits the slope's correlation with `sigma_c0`.
                    let err = l.slope_err / (1.0 - l.slope * l.slope).sqrt();
                    out.push(row(fit_name, a, angle, phi, Some(err), data.len()));
                    angles.push(Datum { x: alpha, y: phi, err: Some(err) });
                }
            }
            if let Some(l) = fit::line(&angles) {
                out.push(row(fit_name, None, &format!("d{angle}_dalpha"), l.slope, Some(l.slope_err), angles.len()));
            }
        }
        SceneKind::NonUniformYielding => {
            for name in ["frozen_fraction", "strain_cv", "strain_cv_exponent", "strain_e1_correlation"] {
                for (alpha, data) in by_alpha(rows, |_| Some(0.0), name) {
                    for d in data {
                        out.push(row("non_uniformity", Some(alpha), name, d.y, d.err, 1));
                    }
                }
            }
        }
        SceneKind::Annealed => {
            for name in [
                "overshoot",
                "sigma_peak",
                "sigma_flow",
                "sigma_plateau",
                "band_exponent",
                "band_width_final",
                "band_strip_exponent",
                "band_strip_width_final",
                "anneal_jumps_per_site",
            ] {
                for (alpha, data) in by_alpha(rows, |_| Some(0.0), name) {
                    for d in data {
                        out.push(row("annealed", Some(alpha), name, d.y, d.err, 1));
                    }
                }
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(alpha: f64, p: f64) -> PointSpec {
        PointSpec { alpha: Some(alpha), p: Some(p), ..Default::default() }
    }

    #[test]
    fn envelope_slope_and_angle_per_alpha() {
        let specs: Vec<(PointSpec, Vec<Scalar>)> = [0.2, 0.4]
            .iter()
            .flat_map(|&a| {
                [0.0, 0.5, 1.0].map(move |p| (spec(a, p), vec![Scalar::new("sigma", 4.0 + a * p, Some(0.01))]))
            })
            .collect();
        let rows: Vec<PointRow> = specs.iter().map(|(s, v)| PointRow { spec: s, scalars: v }).collect();
        let fits = sweep_fits(SceneKind::FailureEnvelope, &rows, Friction::default());
        let get =
            |alpha: Option<f64>, name: &str| fits.iter().find(|f| f.alpha == alpha && f.name == name).unwrap().value;
        assert!((get(Some(0.4), "sin_phi") - 0.4).abs() < 1e-9);
        assert!((get(Some(0.2), "sigma_c0") - 4.0).abs() < 1e-9);
        // phi = asin(alpha): slope between the two alphas.
        let expect = (0.4f64.asin() - 0.2f64.asin()) / 0.2;
        assert!((get(None, "dphi_dalpha") - expect).abs() < 1e-9);
        // Equal errors at p = 0, 0.5, 1: the intercept, an extrapolation from the mean p = 0.5, has
        // correlation -mx / sqrt(mx^2 + sxx / n) = -sqrt(3/5) with the slope.
        let corr = get(Some(0.2), "corr_slope_intercept");
        assert!((corr + 0.6f64.sqrt()).abs() < 1e-9, "{corr}");
    }

    #[test]
    fn nearly_equal_alphas_are_one_group_named_by_the_first() {
        let groups = group_by_alpha([0.3, 0.1, 0.1 + 0.2, 0.1, -0.0, 0.0], |a| *a);
        assert_eq!(groups, vec![(-0.0, vec![-0.0, 0.0]), (0.1, vec![0.1, 0.1]), (0.3, vec![0.3, 0.1 + 0.2])]);
        assert_ne!(0.3, 0.1 + 0.2);
        assert_eq!(AlphaKey::of(0.3), AlphaKey::of(0.1 + 0.2));
        assert_eq!(AlphaKey::of(0.1 + 0.2).alpha().to_string(), "0.3");
    }

    #[test]
    fn theories_agree_for_small_angles() {
        // Karimi-Barrat ~ phi0 / 4, Mohr-Coulomb = phi / 2.
        let phi = 0.1;
        assert!((karimi_barrat_delta_deg(phi) - (phi / 4.0).to_degrees()).abs() < 0.01);
        assert!((mohr_coulomb_delta_deg(phi) - (phi / 2.0).to_degrees()).abs() < 1e-12);
    }

    /// The slip-angle fit of replicas of one point whose deltas are `values`, each ± 0.1.
    fn slip_fit_of_replicas(values: [f64; 2]) -> FitRow {
        let specs: Vec<(PointSpec, Vec<Scalar>)> =
            values.iter().map(|&v| (spec(0.3, 0.0), vec![Scalar::new("delta", v, Some(0.1))])).collect();
        let rows: Vec<PointRow> = specs.iter().map(|(s, v)| PointRow { spec: s, scalars: v }).collect();
        let fits = sweep_fits(SceneKind::SlipOrientation, &rows, Friction::default());
        fits.into_iter().find(|f| f.fit == "slip_angle").unwrap()
    }

    #[test]
    fn replicas_are_averaged_with_their_spread() {
        let d = slip_fit_of_replicas([1.0, 3.0]);
        assert_eq!(d.value, 2.0);
        assert!((d.error.unwrap() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn agreeing_replicas_keep_their_stated_error() {
        let d = slip_fit_of_replicas([2.0, 2.0]);
        // Zero spread, so the two stated errors combined: 0.1 / sqrt(2).
        assert!((d.error.unwrap() - 0.1 / 2f64.sqrt()).abs() < 1e-12, "{d:?}");
    }

    #[test]
    fn flow_curve_rows_carry_errors_and_the_correlation() {
        let specs: Vec<(PointSpec, Vec<Scalar>)> = [0.003f64, 0.01, 0.03, 0.1, 0.3, 1.0]
            .iter()
            .enumerate()
            .map(|(i, &gd)| {
                let noise = 0.005 * if i % 2 == 0 { 1.0 } else { -1.0 };
                let sigma = 3.4 + gd.powf(1.0 / 2.2) + noise;
                (
                    PointSpec { alpha: Some(0.0), gd: Some(gd), ..Default::default() },
                    vec![Scalar::new("sigma", sigma, Some(0.005))],
                )
            })
            .collect();
        let rows: Vec<PointRow> = specs.iter().map(|(s, v)| PointRow { spec: s, scalars: v }).collect();
        let fits = sweep_fits(SceneKind::FlowCurve, &rows, Friction::default());
        let get = |name: &str| fits.iter().find(|f| f.fit == "herschel_bulkley" && f.name == name).unwrap();
        for name in ["sigma_c", "beta", "A"] {
            assert!(get(name).error.is_some_and(|e| e > 0.0), "{:?}", get(name));
        }
        let corr = get("corr_sigma_c_beta").value;
        assert!((-1.0..-0.5).contains(&corr), "{corr}");
    }
}
