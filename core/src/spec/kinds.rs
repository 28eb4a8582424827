//! The choices a point spec names: its model, control, scene, the critical stress's measurement
//! and the maps it returns.

/// Which model a point runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize), serde(rename_all = "snake_case"))]
pub enum ModelKind {
    OneSite,
    Lattice,
}

impl ModelKind {
    pub const ALL: [ModelKind; 2] = [Self::OneSite, Self::Lattice];

    pub fn name(self) -> &'static str {
        match self {
            Self::OneSite => "one_site",
            Self::Lattice => "lattice",
        }
    }
}

/// Strain control (rate `gd` imposed) or stress control (`sigma` imposed).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize), serde(rename_all = "snake_case"))]
pub enum Control {
    #[default]
    Strain,
    Stress,
}

impl Control {
    pub const ALL: [Control; 2] = [Self::Strain, Self::Stress];

    pub fn name(self) -> &'static str {
        match self {
            Self::Strain => "strain",
            Self::Stress => "stress",
        }
    }
}

/// What a point runs: the protocol and what it reports (MODEL.md §3).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize), serde(rename_all = "snake_case"))]
pub enum SceneKind {
    /// A transient, then an averaging window: means with errors, series, maps on request.
    #[default]
    SteadyState,
    /// Fig. 2: one-site sigma and e1 against gd.
    OneSiteFlowCurve,
    /// Fig. 3: lattice sigma and e1 against gd (means only).
    FlowCurve,
    /// Fig. 4-5: angle of maximum correlation of slip in consecutive strain windows.
    SlipOrientation,
    /// Fig. 6: slow-rate flow stress as sigma_c(p).
    FailureEnvelope,
    /// Sec. III: one-site sigma_c(p) with the stochastic potential (local friction angle).
    LocalFriction,
    /// Fig. 7: long-window maps and a non-uniformity number.
    NonUniformYielding,
    /// Fig. 8-10: steady state, annealing of e0, then loading: overshoot and shear band.
    Annealed,
}

impl SceneKind {
    pub const ALL: [SceneKind; 8] = [
        Self::SteadyState,
        Self::OneSiteFlowCurve,
        Self::FlowCurve,
        Self::SlipOrientation,
        Self::FailureEnvelope,
        Self::LocalFriction,
        Self::NonUniformYielding,
        Self::Annealed,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Self::SteadyState => "steady_state",
            Self::OneSiteFlowCurve => "one_site_flow_curve",
            Self::FlowCurve => "flow_curve",
            Self::SlipOrientation => "slip_orientation",
            Self::FailureEnvelope => "failure_envelope",
            Self::LocalFriction => "local_friction",
            Self::NonUniformYielding => "non_uniform_yielding",
            Self::Annealed => "annealed",
        }
    }

    /// The model the scene runs (`None`: the point chooses).
    pub fn model(self) -> Option<ModelKind> {
        match self {
            Self::SteadyState => None,
            Self::OneSiteFlowCurve | Self::LocalFriction => Some(ModelKind::OneSite),
            _ => Some(ModelKind::Lattice),
        }
    }
}

/// How `local_friction` measures the element's critical stress.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize), serde(rename_all = "snake_case"))]
pub enum Critical {
    /// The yield stress of the equilibrium branch, averaged over the basins (no time stepping).
    #[default]
    QuasiStatic,
    /// The flow stress at a slow fixed rate through the spring `k`, averaged over a long window.
    Flow,
}

impl Critical {
    pub const ALL: [Critical; 2] = [Self::QuasiStatic, Self::Flow];

    pub fn name(self) -> &'static str {
        match self {
            Self::QuasiStatic => "quasi_static",
            Self::Flow => "flow",
        }
    }
}

/// Maps a lattice point can return.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize), serde(rename_all = "snake_case"))]
pub enum MapKind {
    /// `e2(end) - e2(start)` of the averaging window, divided by the nominal strain (1 = nominal).
    AccumulatedE2,
    /// `e1` at the end of the window.
    E1,
    /// Basin jumps per site during the window.
    Activity,
}

impl MapKind {
    pub const ALL: [MapKind; 3] = [Self::AccumulatedE2, Self::E1, Self::Activity];

    pub fn name(self) -> &'static str {
        match self {
            Self::AccumulatedE2 => "accumulated_e2",
            Self::E1 => "e1",
            Self::Activity => "activity",
        }
    }
}
