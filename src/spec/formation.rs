use serde::{Deserialize, Serialize};

/// The objectives of Definition 1 (eq. 3). The desired spacing between
/// angular neighbours is always 2 pi / n (Section 5.1), so it is not a field.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FormationSpec {
    /// Desired encirclement radius rho*, m (eq. 3a). Default 0.25.
    pub rho_star: f64,
    /// Desired angular velocity omega* around the target, rad/s, positive =
    /// counter-clockwise (eq. 3b). Default 1.5.
    pub omega_star: f64,
}

impl Default for FormationSpec {
    fn default() -> Self {
        FormationSpec { rho_star: 0.25, omega_star: 1.5 }
    }
}
