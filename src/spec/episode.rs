use serde::{Deserialize, Serialize};

/// Training length and the early-termination rule of Section 5.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EpisodeSpec {
    /// Training episodes. Default 40,000 (Sim I).
    pub episodes: usize,
    /// Steps per episode. Default 60 ("each episode consisted of a 60-step iteration").
    pub steps: usize,
    /// An episode ends early when every robot's three errors are below these.
    pub terminate: TerminationSpec,
    /// Training writes a resumable checkpoint every this many episodes
    /// (and on Ctrl-C); 0 = only on Ctrl-C. Default 1000. Never changes
    /// results: a resumed run is byte-identical to an uninterrupted one.
    pub checkpoint_every: usize,
    /// Keep a copy of the policies, as `policies_at/ep<episode>/`, before
    /// the first episode and after every this many episodes (0 = none, the
    /// default). Claims about what a policy
    /// learned over training (Sim III's target) evaluate these snapshots.
    /// Never changes the training itself.
    pub policy_snapshot_every: usize,
}

impl Default for EpisodeSpec {
    fn default() -> Self {
        EpisodeSpec { episodes: 40_000, steps: 60, terminate: TerminationSpec::default(), checkpoint_every: 1000, policy_snapshot_every: 0 }
    }
}

/// "All errors of the three control objectives in the formation are less
/// than the expected values" (Section 5). The paper gives no values.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TerminationSpec {
    /// Early termination on or off. Default on.
    pub enabled: bool,
    /// |e_rho| threshold, m. Default 0.025 (10% of rho*).
    pub rho: f64,
    /// |e_phi| threshold, rad. Default 0.1.
    pub phi: f64,
    /// |e_omega| threshold, rad/s. Default 0.15 (10% of omega*).
    pub omega: f64,
}

impl Default for TerminationSpec {
    fn default() -> Self {
        TerminationSpec { enabled: true, rho: 0.025, phi: 0.1, omega: 0.15 }
    }
}
