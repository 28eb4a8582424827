//! A sweep's figure, computed once as data: [`scenes::figure`] builds, per scene, the panels of
//! the paper's plot (axes, measured points, fit curves, theory lines, colours) as a
//! [`model::Figure`]. The server serves it as JSON for the dashboard to draw and renders the same
//! data with [`plot`] as SVG or PNG; tools draw their own panels with [`plot`]; [`compare::overlay`] lays several sweeps' figures of
//! one scene over each other. No IO.

pub mod compare;
pub mod model;
pub mod plot;
pub mod scenes;
