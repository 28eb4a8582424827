//! What the API shows, computed once as data and rendered by every route that serves it: the
//! results table (CSV and JSON, the bundle, comparisons), a point's series rows, a map's colours,
//! a goal sweep's progress.

pub mod colormap;
pub mod goal;
pub mod results;
pub mod series;
