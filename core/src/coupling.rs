//! The volume-shear coupling: the amplitude `A(e1) = 1 - tanh(alpha e1)` of the shear potential.
//!
//! MODEL.md §1 explains the sign: the paper prints `1 + tanh`, but only `1 - tanh` with
//! `U2 >= 0` makes dilation soften the material, as its text and results say.

/// `B > UNIQUE_E1 alpha^2` makes `f1(e1)` strictly decreasing for every `U <= 2`, so the volume
/// equilibrium is unique: `max |d/de1 alpha sech^2(alpha e1)| = (4 / (3 sqrt 3)) alpha^2`, times 2.
pub const UNIQUE_E1: f64 = 8.0 / (3.0 * 1.732_050_807_568_877_2);

/// The coupling constant and the bulk modulus, both already validated.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Coupling {
    pub alpha: f64,
    pub b: f64,
}

impl Coupling {
    /// `A(e1) = 1 - tanh(alpha e1)`.
    #[inline]
    pub fn amplitude(&self, e1: f64) -> f64 {
        1.0 - (self.alpha * e1).tanh()
    }

    /// `A(e1)` and `-dA/de1 = alpha sech^2(alpha e1)` together (one `tanh`).
    #[inline]
    pub fn amplitude_and_slope(&self, e1: f64) -> (f64, f64) {
        let t = (self.alpha * e1).tanh();
        (1.0 - t, self.alpha * (1.0 - t * t))
    }

    /// Volume force `f1 = -B e1 + alpha sech^2(alpha e1) U2 - p` for shear energy `u2`.
    #[inline]
    pub fn volume_force(&self, e1: f64, u2: f64, p: f64) -> f64 {
        let (_, slope) = self.amplitude_and_slope(e1);
        -self.b * e1 + slope * u2 - p
    }
}
