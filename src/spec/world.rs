use serde::{Deserialize, Serialize};

/// The arena and everything in it (Table 1 and Section 5).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct WorldSpec {
    /// Side of the square arena, m. Default 2.0 ("2m*2m", Section 5). The
    /// arena spans `[-size/2, size/2]` on both axes.
    pub arena_size: f64,
    /// Integration time step, s. Default 0.1 (not given by the paper; see PAPER.md).
    pub dt: f64,
    /// Number of robots n. Default 3 (Sim I); Sims II and III use 4.
    pub robots: usize,
    /// Robot body (Table 1, "Robot").
    pub robot: BodySpec,
    /// Target body (Table 1, "Target").
    pub target: BodySpec,
    /// Static disc obstacles (Table 1, "Obstacles Number").
    pub obstacles: ObstacleSpec,
    /// Random initial positions ("Randomly Initial Position", Table 1).
    pub spawn: SpawnSpec,
    /// Collision sub-steps per time step; 0 picks the smallest count for which
    /// no body can move more than half the smallest body radius in one sub-step
    /// (so nothing tunnels through anything, even head-on at max speed).
    pub substeps: usize,
}

impl Default for WorldSpec {
    fn default() -> Self {
        WorldSpec {
            arena_size: 2.0,
            dt: 0.1,
            robots: 3,
            robot: BodySpec { max_speed: 0.2, max_accel: 0.2, ..BodySpec::default() },
            target: BodySpec { max_speed: 0.0, max_accel: 0.0, ..BodySpec::default() },
            obstacles: ObstacleSpec::default(),
            spawn: SpawnSpec::default(),
            substeps: 0,
        }
    }
}

/// A disc body with second-order holonomic dynamics.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BodySpec {
    /// Physical radius, m. Default 0.05 (Section 5).
    pub radius: f64,
    /// Safe radius D* of eq. 16, m: contacts are counted and punished when two
    /// bodies are closer than the sum of their safe radii. Default 0.10.
    pub safe_radius: f64,
    /// Mass, kg. Default 1 (Table 1).
    pub mass: f64,
    /// Linear velocity damping c, N s/m (force -c v). Default 0.1 (Table 1).
    pub damping: f64,
    /// Speed limit v_max, m/s (Table 1 "Max Velocity").
    pub max_speed: f64,
    /// Acceleration limit a_max, m/s^2 (Table 1 "Max Acceleration"); the
    /// commanded acceleration vector is clamped to this norm.
    pub max_accel: f64,
}

impl Default for BodySpec {
    fn default() -> Self {
        BodySpec { radius: 0.05, safe_radius: 0.10, mass: 1.0, damping: 0.1, max_speed: 0.2, max_accel: 0.2 }
    }
}

/// Static obstacles, placed at random without overlap at each episode start.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ObstacleSpec {
    /// Number of obstacles. Default 4 (Table 1, Sims I and III; Sim II has 0).
    pub count: usize,
    /// Smallest obstacle radius, m. Default 0.05 (Section 5).
    pub radius_min: f64,
    /// Largest obstacle radius, m. Default 0.07 (Section 5).
    pub radius_max: f64,
    /// Safe radius D* of an obstacle = its radius + this margin, m. Default 0.05.
    pub safe_margin: f64,
    /// Smallest distance from an obstacle's centre to the target's start, m.
    /// Default 0.45: keeps the rho* ring free at the start (the paper is silent).
    pub min_distance_to_target: f64,
}

impl Default for ObstacleSpec {
    fn default() -> Self {
        ObstacleSpec { count: 4, radius_min: 0.05, radius_max: 0.07, safe_margin: 0.05, min_distance_to_target: 0.45 }
    }
}

/// Where bodies start. All positions are drawn from the environment stream;
/// a draw that overlaps anything placed before it is redrawn.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SpawnSpec {
    /// The target starts uniformly in the centred square of this half-width, m.
    /// Default 0.5.
    pub target_half_width: f64,
    /// Robots start at a distance from the target drawn uniformly in
    /// `[robot_distance_min, robot_distance_max]`, m, at a uniform bearing,
    /// clipped to the arena. Defaults 0.15 and 0.9.
    pub robot_distance_min: f64,
    /// See `robot_distance_min`.
    pub robot_distance_max: f64,
    /// Free space kept between any two bodies at the start, m. Default 0.02.
    pub clearance: f64,
}

impl Default for SpawnSpec {
    fn default() -> Self {
        SpawnSpec { target_half_width: 0.5, robot_distance_min: 0.15, robot_distance_max: 0.9, clearance: 0.02 }
    }
}
