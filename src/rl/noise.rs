//! Exploration noise: Gaussian or Ornstein-Uhlenbeck, with a linearly
//! decaying scale.

use crate::rng::{self, Stream};
use serde::{Deserialize, Serialize};

/// Which noise process is added to the actor's action.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum NoiseProcess {
    /// Independent `N(0, sigma^2)` per action component and step.
    Gaussian,
    /// Ornstein-Uhlenbeck around 0:
    /// `x <- x + theta * (0 - x) * dt + sigma * sqrt(dt) * N(0, 1)`,
    /// state reset to 0 by [`Noise::reset`] (once per episode).
    OrnsteinUhlenbeck {
        /// Mean-reversion rate (1/s; 0.15 in the DDPG paper).
        theta: f64,
        /// Time step (s; 1e-2 in OpenAI baselines' OU noise).
        dt: f64,
    },
}

/// Exploration-noise configuration (actions live in [-1, 1]).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NoiseConfig {
    /// Process kind (default `Gaussian`).
    #[serde(default = "default_process")]
    pub process: NoiseProcess,
    /// Noise scale at noisy step 0, in action units (default 0.1).
    #[serde(default = "default_sigma")]
    pub sigma_start: f64,
    /// Noise scale after `decay_steps` noisy steps, in action units
    /// (default 0.1, i.e. constant).
    #[serde(default = "default_sigma")]
    pub sigma_end: f64,
    /// Number of noisy actions (per learner) over which sigma moves linearly
    /// from `sigma_start` to `sigma_end`; 0 means `sigma_end` from the start
    /// (default 0).
    #[serde(default)]
    pub decay_steps: u64,
}

fn default_process() -> NoiseProcess {
    NoiseProcess::Gaussian
}
fn default_sigma() -> f64 {
    0.1
}

impl Default for NoiseConfig {
    fn default() -> Self {
        NoiseConfig { process: NoiseProcess::Gaussian, sigma_start: 0.1, sigma_end: 0.1, decay_steps: 0 }
    }
}

impl NoiseConfig {
    /// Sigma after `step` noisy actions.
    pub fn sigma_at(&self, step: u64) -> f64 {
        if step >= self.decay_steps {
            self.sigma_end
        } else {
            let f = step as f64 / self.decay_steps as f64;
            self.sigma_start + (self.sigma_end - self.sigma_start) * f
        }
    }
}

/// Noise state for one learner (owns its stream).
#[derive(Clone, Debug)]
pub struct Noise {
    pub config: NoiseConfig,
    rng: Stream,
    state: Vec<f64>,
    steps: u64,
}

impl Noise {
    pub fn new(config: NoiseConfig, act_dim: usize, rng: Stream) -> Self {
        Noise { config, rng, state: vec![0.0; act_dim], steps: 0 }
    }

    /// Resets the OU state to 0 (call at every episode start). The sigma
    /// schedule is not reset.
    pub fn reset(&mut self) {
        self.state.fill(0.0);
    }

    /// Noisy actions drawn so far (drives the sigma schedule).
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Current sigma.
    pub fn sigma(&self) -> f64 {
        self.config.sigma_at(self.steps)
    }

    /// Adds one noise sample to `action` and clips it to [-1, 1].
    pub fn perturb(&mut self, action: &mut [f32]) {
        let sigma = self.sigma();
        self.steps += 1;
        for (a, x) in action.iter_mut().zip(self.state.iter_mut()) {
            let n = rng::normal(&mut self.rng);
            let e = match self.config.process {
                NoiseProcess::Gaussian => sigma * n,
                NoiseProcess::OrnsteinUhlenbeck { theta, dt } => {
                    *x += theta * (0.0 - *x) * dt + sigma * dt.sqrt() * n;
                    *x
                }
            };
            *a = (*a as f64 + e).clamp(-1.0, 1.0) as f32;
        }
    }

    /// Appends the stream position, OU state and schedule step.
    pub fn write_state(&self, w: &mut crate::codec::Writer) {
        w.tag(b"NOIS");
        w.stream(&self.rng);
        w.f64s(&self.state);
        w.u64(self.steps);
    }

    pub fn read_state(&mut self, r: &mut crate::codec::Reader<'_>) -> Result<(), crate::codec::DecodeError> {
        r.tag(b"NOIS")?;
        r.stream_into("noise stream", &mut self.rng)?;
        r.f64s_into("noise state", &mut self.state)?;
        self.steps = r.u64("noise steps")?;
        Ok(())
    }

    /// Uniform random action in [-1, 1) from the noise stream (for warm-up).
    pub fn random_action(&mut self, action: &mut [f32]) {
        for a in action.iter_mut() {
            *a = rng::uniform(&mut self.rng, -1.0, 1.0) as f32;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sigma_schedule_is_linear_then_flat() {
        let c = NoiseConfig { sigma_start: 0.5, sigma_end: 0.1, decay_steps: 100, ..Default::default() };
        assert_eq!(c.sigma_at(0), 0.5);
        assert!((c.sigma_at(50) - 0.3).abs() < 1e-12);
        assert_eq!(c.sigma_at(100), 0.1);
        assert_eq!(c.sigma_at(10_000), 0.1);
    }

    #[test]
    fn config_parses_from_ron_and_rejects_unknown_fields() {
        let c: NoiseConfig =
            ron::from_str("(process: OrnsteinUhlenbeck(theta: 0.15, dt: 0.01), sigma_start: 0.3, sigma_end: 0.05, decay_steps: 1000)")
                .unwrap();
        assert_eq!(c.process, NoiseProcess::OrnsteinUhlenbeck { theta: 0.15, dt: 0.01 });
        assert!(ron::from_str::<NoiseConfig>("(sigma: 0.1)").is_err());
    }

    #[test]
    fn ou_is_reset_and_correlated() {
        let c = NoiseConfig { process: NoiseProcess::OrnsteinUhlenbeck { theta: 0.15, dt: 0.01 }, ..Default::default() };
        let mut n = Noise::new(c, 1, crate::rng::stream(0, crate::rng::Purpose::LearnerNoise, 0));
        let mut a = [0.0f32];
        for _ in 0..10 {
            a[0] = 0.0;
            n.perturb(&mut a);
        }
        assert!(n.state[0] != 0.0);
        n.reset();
        assert_eq!(n.state[0], 0.0);
    }
}
