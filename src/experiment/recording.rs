//! A recorded evaluation episode for `encircle replay`: per step, what one
//! animation frame draws. It is filled in by an [`EpisodeRecorder`] on the
//! same `run_episode` loop that `encircle eval` scores, so a replay shows
//! the scored episode and not a re-implementation of it.

use super::episode::{EpisodeRecorder, EpisodeSummary};
use crate::env::StepMetrics;
use super::driver::Driver;
use crate::formation::FormationState;
use crate::math::{Pos2, Vec2};
use crate::sim::{Who, World};

/// One contact within safe radii (eq. 16) at one step: robot `robot`
/// touches the body or obstacle centred at `other`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Contact {
    pub robot: usize,
    pub other: Pos2,
}

/// The world and the formation errors at one step.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct StepRecord {
    /// Simulated time, s.
    pub time: f64,
    pub robots: Vec<Pos2>,
    pub target: Pos2,
    pub target_vel: Vec2,
    /// This step's contacts, every robot's (none at step 0: nothing is counted before the first step).
    pub contacts: Vec<Contact>,
    /// Means over the robots of |e_rho| (m), |e_phi| (rad), |e_omega| (rad/s).
    pub mean_abs_e_rho: f64,
    pub mean_abs_e_phi: f64,
    pub mean_abs_e_omega: f64,
    /// Contacts counted since the start: the episode's collisions in `eval`.
    pub contacts_so_far: u32,
    /// The target strictly inside the robots' convex hull.
    pub enclosed: bool,
}

/// One controller's run of one evaluation episode, step by step.
#[derive(Clone, Debug, PartialEq)]
pub struct RecordedEpisode {
    pub episode: usize,
    pub driver: Driver,
    pub robot_radius: f64,
    pub robot_safe_radius: f64,
    pub target_radius: f64,
    /// Centre and radius of each obstacle (they do not move).
    pub obstacles: Vec<(Pos2, f64)>,
    /// Step 0 is the state after reset, then one record per step.
    pub steps: Vec<StepRecord>,
    /// What `encircle eval` aggregates for this episode.
    pub summary: EpisodeSummary,
}

/// Collects [`StepRecord`]s as the episode runs, and the layout at reset.
pub struct StepRecorder {
    pub episode: RecordedEpisode,
    contacts_so_far: u32,
}

impl StepRecorder {
    pub fn new(episode: usize, driver: Driver) -> Self {
        let episode = RecordedEpisode {
            episode,
            driver,
            robot_radius: 0.0,
            robot_safe_radius: 0.0,
            target_radius: 0.0,
            obstacles: Vec::new(),
            steps: Vec::new(),
            summary: EpisodeSummary::default(),
        };
        StepRecorder { episode, contacts_so_far: 0 }
    }

    fn record(&mut self, world: &World, f: &FormationState, counted: Option<&[StepMetrics]>) {
        let s = &world.state;
        let mut contacts = Vec::new();
        if let Some(m) = counted {
            for (i, counted) in m.iter().enumerate() {
                let before = contacts.len();
                contacts.extend(world.contact_partners(Who::Robot(i)).map(|(other, _)| Contact { robot: i, other }));
                assert_eq!((contacts.len() - before) as u32, counted.contacts, "robot {i}: drawn and counted contacts differ");
                self.contacts_so_far += counted.contacts;
            }
        }
        let n = f.robots.len().max(1) as f64;
        let mean = |e: fn(&crate::formation::RobotPolar) -> f64| f.robots.iter().map(|r| e(r).abs()).sum::<f64>() / n;
        self.episode.steps.push(StepRecord {
            time: s.time,
            robots: s.robots.iter().map(|b| b.pos).collect(),
            target: s.target.pos,
            target_vel: s.target.vel,
            contacts,
            mean_abs_e_rho: mean(|r| r.e_rho),
            mean_abs_e_phi: mean(|r| r.e_phi),
            mean_abs_e_omega: mean(|r| r.e_omega),
            contacts_so_far: self.contacts_so_far,
            enclosed: f.enclosed,
        });
    }
}

impl EpisodeRecorder for StepRecorder {
    fn start(&mut self, world: &World, f: &FormationState) {
        let s = &world.state;
        let e = &mut self.episode;
        (e.robot_radius, e.robot_safe_radius) = s.robots.first().map(|b| (b.radius, b.safe_radius)).unwrap_or_default();
        e.target_radius = s.target.radius;
        e.obstacles = s.obstacles.iter().map(|o| (o.pos, o.radius)).collect();
        self.record(world, f, None);
    }
    fn step(&mut self, _step: usize, world: &World, f: &FormationState, m: &[StepMetrics]) {
        self.record(world, f, Some(m));
    }
}
