//! The information a flow curve's design carries about its Herschel-Bulkley parameters: the
//! Fisher matrix `F = sum_i j_i j_i^T / v_i` of `sigma = sigma_c + c gd^n` in `(sigma_c, c, n)`
//! (the parametrisation `core::analysis::fit::herschel_bulkley` solves in), and how a goal's
//! variance `g^T F^-1 g` changes when one design point is added or made more precise
//! (Sherman-Morrison: a rank-one update of `F`).

/// `sigma = sigma_c + c gd^n` at a fit's optimum.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Curve {
    pub sigma_c: f64,
    pub c: f64,
    pub n: f64,
}

impl Curve {
    /// From the core fit's `(sigma_c, beta, A)`: `n = 1 / beta`, `c = A^(-1/beta)`.
    pub fn from_fit(sigma_c: f64, beta: f64, a: f64) -> Curve {
        Curve { sigma_c, c: a.powf(-1.0 / beta), n: 1.0 / beta }
    }

    pub fn sigma(&self, gd: f64) -> f64 {
        self.sigma_c + self.c * gd.powf(self.n)
    }

    /// `d sigma / d(sigma_c, c, n)` at `gd`.
    pub fn jacobian(&self, gd: f64) -> [f64; 3] {
        let x = gd.powf(self.n);
        [1.0, x, self.c * x * gd.ln()]
    }
}

/// `F^-1` of a design, and the goal's gradient in `(sigma_c, c, n)`.
#[derive(Debug, Clone)]
pub struct Information {
    curve: Curve,
    gradient: [f64; 3],
    /// `F^-1`, kept up to date as points are added.
    inverse: [[f64; 3]; 3],
}

fn mul(m: &[[f64; 3]; 3], v: &[f64; 3]) -> [f64; 3] {
    std::array::from_fn(|i| (0..3).map(|j| m[i][j] * v[j]).sum())
}

fn dot(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    (0..3).map(|i| a[i] * b[i]).sum()
}

/// Inverse of a symmetric 3x3 matrix by cofactors; `None` unless clearly positive definite.
fn inverse(m: [[f64; 3]; 3]) -> Option<[[f64; 3]; 3]> {
    let cof = |i: usize, j: usize| {
        let (r0, r1, c0, c1) = ((i + 1) % 3, (i + 2) % 3, (j + 1) % 3, (j + 2) % 3);
        m[r0][c0] * m[r1][c1] - m[r0][c1] * m[r1][c0]
    };
    let det = m[0][0] * cof(0, 0) + m[0][1] * cof(0, 1) + m[0][2] * cof(0, 2);
    // Relative to the diagonal's product: a rank-deficient design leaves a rounding residue.
    (det.is_finite() && det > 1e-10 * m[0][0] * m[1][1] * m[2][2])
        .then(|| std::array::from_fn(|i| std::array::from_fn(|j| cof(j, i) / det)))
}

impl Information {
    /// The design `(gd_i, v_i)` (`v_i` each point's effective variance) about `curve`, for the
    /// goal whose gradient in `(sigma_c, c, n)` is `gradient`; `None` if the design cannot
    /// determine the three parameters (fewer than three distinct rates).
    pub fn new(curve: Curve, gradient: [f64; 3], design: &[(f64, f64)]) -> Option<Information> {
        let mut fisher = [[0.0; 3]; 3];
        for &(gd, v) in design {
            let j = curve.jacobian(gd);
            for (a, row) in fisher.iter_mut().enumerate() {
                for (b, f) in row.iter_mut().enumerate() {
                    *f += j[a] * j[b] / v;
                }
            }
        }
        Some(Information { curve, gradient, inverse: inverse(fisher)? })
    }

    /// The goal's variance `g^T F^-1 g`.
    pub fn variance(&self) -> f64 {
        dot(&self.gradient, &mul(&self.inverse, &self.gradient)).max(0.0)
    }

    /// The goal's variance once the weight at `gd` grows by `dw` (a new point of variance `v`:
    /// `dw = 1 / v`; a point made more precise: `1 / v_new - 1 / v_old`).
    pub fn variance_with(&self, gd: f64, dw: f64) -> f64 {
        let j = self.curve.jacobian(gd);
        let fj = mul(&self.inverse, &j);
        let gfj = dot(&self.gradient, &fj);
        (self.variance() - dw * gfj * gfj / (1.0 + dw * dot(&j, &fj))).max(0.0)
    }

    /// Adds weight `dw` at `gd` to the design.
    pub fn add(&mut self, gd: f64, dw: f64) {
        let j = self.curve.jacobian(gd);
        let fj = mul(&self.inverse, &j);
        let denominator = 1.0 + dw * dot(&j, &fj);
        for a in 0..3 {
            for b in 0..3 {
                self.inverse[a][b] -= dw * fj[a] * fj[b] / denominator;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The rank-one update against a matrix inverted anew with the point added.
    #[test]
    fn an_added_point_updates_the_variance_as_a_fresh_inversion_does() {
        let curve = Curve { sigma_c: 3.4, c: 1.0, n: 0.45 };
        let design = [(0.003, 1e-4), (0.03, 2e-4), (0.3, 1e-4), (1.0, 4e-4)];
        let gradient = [1.0, 0.0, 0.0];
        let mut info = Information::new(curve, gradient, &design).unwrap();
        let predicted = info.variance_with(0.01, 1.0 / 5e-5);
        info.add(0.01, 1.0 / 5e-5);
        let mut more = design.to_vec();
        more.push((0.01, 5e-5));
        let fresh = Information::new(curve, gradient, &more).unwrap().variance();
        assert!((predicted - fresh).abs() < 1e-9 * fresh, "{predicted} {fresh}");
        assert!((info.variance() - fresh).abs() < 1e-9 * fresh, "{} {fresh}", info.variance());
        assert!(fresh < Information::new(curve, gradient, &design).unwrap().variance());
    }

    /// The goal's variance `g^T M^-1 g` of the design `(gd_i, information weight_i)`, and
    /// `j(gd)^T M^-1 g` at each of `at`.
    fn variance_and_sensitivities(curve: &Curve, g: &[f64; 3], design: &[(f64, f64)], at: &[f64]) -> (f64, Vec<f64>) {
        // An information weight w is a point of variance 1 / w.
        let design: Vec<(f64, f64)> = design.iter().map(|&(gd, w)| (gd, 1.0 / w)).collect();
        let info = Information::new(*curve, *g, &design).expect("a design of three rates or more");
        let mg = mul(&info.inverse, g);
        (info.variance(), at.iter().map(|&gd| dot(&curve.jacobian(gd), &mg)).collect())
    }

    /// `u` with `m^T u = g`, by Cramer's rule; `None` when `m` is singular.
    fn solve_transposed(m: [[f64; 3]; 3], g: [f64; 3]) -> Option<[f64; 3]> {
        let t: [[f64; 3]; 3] = std::array::from_fn(|i| std::array::from_fn(|j| m[j][i]));
        let det = |a: &[[f64; 3]; 3]| {
            a[0][0] * (a[1][1] * a[2][2] - a[1][2] * a[2][1]) - a[0][1] * (a[1][0] * a[2][2] - a[1][2] * a[2][0])
                + a[0][2] * (a[1][0] * a[2][1] - a[1][1] * a[2][0])
        };
        let d = det(&t);
        (d.abs() > 1e-14).then(|| {
            std::array::from_fn(|k| {
                let mut a = t;
                for (row, gi) in a.iter_mut().zip(&g) {
                    row[k] = *gi;
                }
                det(&a) / d
            })
        })
    }

    /// What any choice of points can gain over the best uniform grid, for `sigma_c`: a point at
    /// `gd` that costs `C` states a variance `kappa / (gd C)` (a time average's variance falls as
    /// 1/strain, and a unit of strain costs 1/gd), so a cost fraction `w` at `gd` carries the
    /// information `gd w j j^T / kappa`. A uniform grid of N rates, log-spaced, each run to the
    /// same strain (or target) carries equal information at every rate. The best design is the
    /// c-optimal one over a grid of 120 rates, found exactly (every three rates, with their
    /// best weights) and checked by the equivalence theorem (no rate would add more than the
    /// design's variance). The ratio of the two variances at equal cost is the most a planner
    /// can save, before any point's fixed cost (its transient) and with errors known exactly:
    /// the 3x is out of its reach for these curves.
    #[test]
    fn no_design_beats_the_best_uniform_grid_by_3x() {
        // The draft lattice's curves over the studies' range (docs/adaptive; at alpha = 0 through
        // the references' sigma_c and the mean sigma at two rates, at alpha = 0.2 fitted to the
        // mean sigma at each rate of the studies' independent points), and the planner's
        // synthetic curve over its range.
        let cases = [
            ("L = 16, alpha = 0", Curve { sigma_c: 3.6053, c: 0.9435, n: 0.4061 }, (0.05, 1.0)),
            ("L = 32, alpha = 0", Curve { sigma_c: 3.7169, c: 0.850, n: 0.4636 }, (0.05, 1.0)),
            ("L = 16, alpha = 0.2", Curve { sigma_c: 3.558, c: 0.964, n: 0.45 }, (0.05, 1.0)),
            ("L = 32, alpha = 0.2", Curve { sigma_c: 3.650, c: 0.890, n: 0.495 }, (0.05, 1.0)),
            ("synthetic", Curve { sigma_c: 3.4, c: 1.0, n: 1.0 / 2.2 }, (0.003, 1.0)),
        ];
        let g = [1.0, 0.0, 0.0];
        // `b` of the calibration (`err^2 W ~ gd^b`): fitted on the lattice studies' independent
        // points it is 0.06 or less in size; a point's information per cost goes as
        // `gd^(1 - b)`. The synthetic curve's points have b = 0.
        let bs = |name: &str| if name == "synthetic" { vec![0.0] } else { vec![-0.1, 0.0, 0.1] };
        for ((name, curve, (lo, hi)), b) in cases.into_iter().flat_map(|c| bs(c.0).into_iter().map(move |b| (c, b))) {
            let (lo, hi): (f64, f64) = (lo, hi);
            let per_cost = |gd: f64| gd.powf(1.0 - b);
            let log_spaced =
                |n: usize| -> Vec<f64> { (0..n).map(|i| lo * (hi / lo).powf(i as f64 / (n - 1) as f64)).collect() };
            // A uniform grid at unit cost: each rate's cost fraction is 1/gd over their sum.
            let (best_n, uniform) = (3..=40)
                .map(|n| {
                    let rates = log_spaced(n);
                    let total: f64 = rates.iter().map(|gd| 1.0 / gd).sum();
                    let design: Vec<(f64, f64)> = rates.iter().map(|&gd| (gd, per_cost(gd) / gd / total)).collect();
                    (n, variance_and_sensitivities(&curve, &g, &design, &[]).0)
                })
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .unwrap();
            // A c-optimal design needs at most three rates (Elfving): over every three of the
            // grid, with `u = J^-T g` (`J`'s rows the three Jacobians), the best weights are
            // `w_i ~ |u_i| / sqrt(gd_i)` and the variance `(sum |u_i| / sqrt(gd_i))^2`.
            let rates = log_spaced(120);
            let mut best = (f64::INFINITY, [0usize; 3], [0.0; 3]);
            for a in 0..rates.len() {
                for b in a + 1..rates.len() {
                    for c in b + 1..rates.len() {
                        let three = [rates[a], rates[b], rates[c]];
                        let Some(u) = solve_transposed(three.map(|gd| curve.jacobian(gd)), g) else { continue };
                        let r: [f64; 3] = std::array::from_fn(|i| u[i].abs() / per_cost(three[i]).sqrt());
                        let v = r.iter().sum::<f64>().powi(2);
                        if v < best.0 {
                            let total: f64 = r.iter().sum();
                            best = (v, [a, b, c], r.map(|r| r / total));
                        }
                    }
                }
            }
            let (optimum, support, weights) = best;
            // Its check: at the optimum no rate of the grid adds more than the variance itself.
            let design: Vec<(f64, f64)> =
                support.iter().zip(&weights).map(|(&i, &w)| (rates[i], per_cost(rates[i]) * w)).collect();
            let (v, s) = variance_and_sensitivities(&curve, &g, &design, &rates);
            let worst = rates.iter().zip(&s).map(|(&gd, s)| per_cost(gd) * s * s / v).fold(0.0, f64::max);
            assert!(
                (v - optimum).abs() < 1e-9 * optimum && worst < 1.0 + 1e-6,
                "{name}, b = {b}: {v} {optimum} {worst}"
            );
            let support: Vec<String> = support
                .iter()
                .zip(&weights)
                .map(|(&i, w)| format!("{:.3} ({:.0} % of the cost)", rates[i], 100.0 * w))
                .collect();
            let gain = uniform / optimum;
            eprintln!(
                "measured: {name}, b = {b}: best uniform grid {best_n} rates; best design {}; gain at most {gain:.2}",
                support.join(", ")
            );
            assert!(gain > 1.0 && gain < 3.0, "{name}, b = {b}: {gain}");
        }
    }

    #[test]
    fn two_rates_cannot_determine_three_parameters() {
        let curve = Curve { sigma_c: 1.0, c: 1.0, n: 0.5 };
        assert!(Information::new(curve, [1.0, 0.0, 0.0], &[(0.1, 1.0), (1.0, 1.0), (0.1, 2.0)]).is_none());
    }
}
