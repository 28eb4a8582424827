//! Target errors: what a user writes per observable (`"sigma": "0.25%"`), its tolerance, and the
//! typed target a protocol runs to.

use crate::observable::Observable;

/// A target error as written: a number (absolute) or a text, `"0.5%"` (relative) or a number.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize), serde(untagged))]
pub enum TargetValue {
    Absolute(f64),
    Text(String),
}

impl TargetValue {
    /// The canonical form: numbers as numbers, percentages as the shortest `"x%"`; text that
    /// is neither is kept for [`TargetValue::tolerance`] to refuse.
    pub fn normalized(self) -> Self {
        match self.tolerance() {
            Ok(Tolerance::Absolute(a)) => Self::Absolute(a),
            Ok(Tolerance::Relative(r)) => Self::Text(format!("{}%", r * 100.0)),
            Err(_) => self,
        }
    }

    /// The tolerance written, or why it is not one.
    pub fn tolerance(&self) -> Result<Tolerance, String> {
        let positive = |v: f64, what: &str| {
            if v.is_finite() && v > 0.0 {
                Ok(v)
            } else {
                Err(format!("{what} must be a finite number above 0"))
            }
        };
        match self {
            Self::Absolute(a) => positive(*a, "an absolute error").map(Tolerance::Absolute),
            Self::Text(t) => {
                let t = t.trim();
                if let Some(pct) = t.strip_suffix('%') {
                    let v: f64 = pct.trim().parse().map_err(|_| format!("{t:?} is not a percentage"))?;
                    let v = positive(v, "a relative error")?;
                    if v > 100.0 {
                        return Err(format!("a relative error must be in (0%, 100%], got {t}"));
                    }
                    Ok(Tolerance::Relative(v / 100.0))
                } else {
                    let v: f64 =
                        t.parse().map_err(|_| format!("{t:?} is neither a number nor a percentage like \"0.5%\""))?;
                    positive(v, "an absolute error").map(Tolerance::Absolute)
                }
            }
        }
    }
}

/// How small an error must be.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Tolerance {
    Absolute(f64),
    /// A fraction of the value's magnitude (`"0.5%"` is 0.005).
    Relative(f64),
}

impl Tolerance {
    /// The largest error the tolerance allows for a mean `value`.
    pub fn bound(self, value: f64) -> f64 {
        match self {
            Self::Absolute(a) => a,
            Self::Relative(r) => r * value.abs(),
        }
    }
}

/// A target error for one observable.
#[derive(Debug, Clone, PartialEq)]
pub struct Target {
    /// One that [`Observable::takes_target_under`] the point's control.
    pub observable: Observable,
    pub tolerance: Tolerance,
}
