use serde::{Deserialize, Serialize};

/// Reward shaping of Section 4.2 (eqs. 16-20) and Section 5.3 (eqs. 21-22).
/// Defaults put r_rho, r_phi, r_omega in [0, 20] and r_c in [-20, 0], as the
/// paper says; see PAPER.md for how each constant was chosen.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RewardSpec {
    /// Priority gates of eqs. 17-19 on (Sim I second experiment, Sims II, III)
    /// or off (Sim I first experiment: the same terms, no gates).
    pub priority: bool,
    /// k1 of eq. 16, 1/m^2. Default 2000: a full safe-zone overlap of 0.1 m costs 20.
    pub k1: f64,
    /// k2 of eq. 17, 1/m. Default 20: r_rho falls from 20 to 0 over 1 m of |e_rho|.
    pub k2: f64,
    /// k3 of eq. 18, 1/rad. Default 20/pi: r_phi falls to 0 at |e_phi| = pi.
    pub k3: f64,
    /// k4 of eq. 19, s/rad. Default 20/3: r_omega falls to 0 at |e_omega| = 3 rad/s.
    pub k4: f64,
    /// k5 of eq. 21 (target escape), 1/m. Default 5.
    pub k5: f64,
    /// k6 of eq. 22 (robot reward on target distance), 1/m. Default 5.
    pub k6: f64,
    /// k7 of eq. 22 (robot reward on target speed), s/m. Default 5.
    pub k7: f64,
    /// alpha1..alpha4 of eq. 20 (weights of r_c, r_rho, r_phi, r_omega). Default 1 each.
    pub alpha: [f64; 4],
    /// max(r_rho), max(r_phi), max(r_omega) of eqs. 17-19. Default 20.
    pub term_max: f64,
    /// Lower cap of the summed collision penalty r_c, eq. 16. Default -20.
    pub collision_min: f64,
    /// Eq. 17 gate: r_rho is paid while the collision counter is at most this. Default 1.
    pub rho_gate_max_contacts: u32,
    /// Whether eq. 17's collision counter counts this step's contacts or all
    /// contacts so far in the episode. Default `Step`.
    pub rho_gate_scope: CollisionGateScope,
    /// Eq. 18 gate: r_phi is paid while |e_rho| <= this, m. Default 0.05
    /// (= 0.05 max(e_rho) with max(e_rho) = term_max / k2 = 1 m).
    pub phi_gate_rho_error: f64,
    /// Eq. 19 gate: r_omega is paid while |e_phi| <= this, rad. Default pi/12.
    pub omega_gate_phi_error: f64,
    /// Eq. 21: the "dangerous" distance d_e, m: r_e = k5 sum_i (|p_t - p_i| - d_e),
    /// clamped to [-term_max, term_max]. Default 0.5.
    pub escape_distance: f64,
}

/// What eq. 17's collision counter counts.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum CollisionGateScope {
    /// Contacts of this robot in the current step.
    Step,
    /// Contacts of this robot summed over the episode so far.
    Episode,
}

impl Default for RewardSpec {
    fn default() -> Self {
        RewardSpec {
            priority: true,
            k1: 2000.0,
            k2: 20.0,
            k3: 20.0 / crate::math::PI,
            k4: 20.0 / 3.0,
            k5: 5.0,
            k6: 5.0,
            k7: 5.0,
            alpha: [1.0; 4],
            term_max: 20.0,
            collision_min: -20.0,
            rho_gate_max_contacts: 1,
            rho_gate_scope: CollisionGateScope::Step,
            phi_gate_rho_error: 0.05,
            omega_gate_phi_error: crate::math::PI / 12.0,
            escape_distance: 0.5,
        }
    }
}
