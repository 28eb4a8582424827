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

    #[test]
    fn two_rates_cannot_determine_three_parameters() {
        let curve = Curve { sigma_c: 1.0, c: 1.0, n: 0.5 };
        assert!(Information::new(curve, [1.0, 0.0, 0.0], &[(0.1, 1.0), (1.0, 1.0), (0.1, 2.0)]).is_none());
    }
}
