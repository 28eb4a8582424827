//! The point specification: what a user writes (flat, every field optional but `model`), its
//! defaults, and its validation into a [`Point`] of typed parameters that cannot be wrong.
//!
//! Fields that do not apply to the chosen model or control mode are refused rather than ignored,
//! so a typo or a misplaced parameter never silently changes what runs.
//!
//! | module | its one job |
//! |---|---|
//! | [`kinds`] | the named choices: model, control, scene, critical stress, maps |
//! | [`fields`] | [`PointSpec`], the field table [`FIELDS`], limits and defaults |
//! | [`normalize`] | defaults filled in, fields that do not apply refused: [`NormalizedSpec`] |
//! | [`validate`] | a normalized spec into a typed [`Point`] |
//! | [`point`] | what a validated point runs and costs |
//! | [`parsed`] | a [`NormalizedPoint`]: the normalized spec and its point, parsed once |
//! | [`target`] | target errors as written and as run |
//! | [`extend`] | which spec extends a done point |

pub mod extend;
pub mod fields;
pub mod kinds;
pub mod normalize;
pub mod parsed;
pub mod point;
pub mod target;
pub mod validate;

pub use crate::preset::Preset;
pub use crate::real::Precision;
pub use fields::{
    defaults, Field, PointSpec, Range, FIELDS, MAX_DIFFUSION_DT, MAX_REPLICAS, MAX_SERIES_POINTS, MAX_SITE_STEPS,
    MAX_SPAN, MAX_WINDOWS,
};
pub use kinds::{Control, Critical, MapKind, ModelKind, SceneKind};
pub use normalize::{can_chain, chains, NormalizedSpec, CHAINED_FIRST_RUN, CHAINED_LONG_LIVED_ALPHA};
pub use parsed::{AsPoint, NormalizedPoint};
pub use point::{AnnealProtocol, Point, PointRun, Protocol, Span};
pub use target::{Target, TargetValue, Tolerance};
