//! Exploration noise: Gaussian or Ornstein-Uhlenbeck, with a linearly
//! decaying scale.

use crate::rng::{self, Stream};
pub use crate::spec::NoiseBound;

/// Which noise process is added to the actor's action.
#[derive(Clone, Copy, Debug, PartialEq)]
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

/// Exploration-noise configuration (actions live in [-1, 1]), converted
/// from the spec's `learner.noise` (which holds the defaults).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NoiseConfig {
    /// Process kind.
    pub process: NoiseProcess,
    /// Noise scale at noisy step 0, in action units.
    pub sigma_start: f64,
    /// Noise scale after `decay_steps` noisy steps, in action units.
    pub sigma_end: f64,
    /// Number of noisy actions (per learner) over which sigma moves linearly
    /// from `sigma_start` to `sigma_end`; 0 means `sigma_end` from the start.
    pub decay_steps: u64,
    /// What happens to a noisy action outside [-1, 1].
    pub bound: NoiseBound,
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

impl NoiseBound {
    /// Brings the noisy action `v` into [-1, 1].
    pub fn apply(self, v: f64) -> f64 {
        let v = match self {
            NoiseBound::Clip => v,
            NoiseBound::Reflect if v > 1.0 => 2.0 - v,
            NoiseBound::Reflect if v < -1.0 => -2.0 - v,
            NoiseBound::Reflect => v,
        };
        v.clamp(-1.0, 1.0)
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
            *a = self.config.bound.apply(*a as f64 + e) as f32;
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

    fn config(process: NoiseProcess, sigma_start: f64, sigma_end: f64, decay_steps: u64) -> NoiseConfig {
        NoiseConfig { process, sigma_start, sigma_end, decay_steps, bound: NoiseBound::Clip }
    }

    #[test]
    fn reflect_keeps_a_spread_at_the_bound_and_clip_piles_up_on_it() {
        assert_eq!(NoiseBound::Reflect.apply(1.25), 0.75);
        assert_eq!(NoiseBound::Reflect.apply(-1.5), -0.5);
        assert_eq!(NoiseBound::Reflect.apply(0.5), 0.5);
        assert_eq!(NoiseBound::Reflect.apply(3.5), -1.0, "beyond the reflection: clipped");
        assert_eq!(NoiseBound::Clip.apply(1.25), 1.0);
        // An actor at the bound: half its clipped noisy actions sit at 1,
        // none of its reflected ones do.
        let mut rng = crate::rng::stream(0, crate::rng::Purpose::LearnerNoise, 0);
        let (mut at_bound_clip, mut at_bound_reflect) = (0, 0);
        for _ in 0..1000 {
            let v = 1.0 + 0.3 * rng::normal(&mut rng);
            at_bound_clip += (NoiseBound::Clip.apply(v) == 1.0) as u32;
            at_bound_reflect += (NoiseBound::Reflect.apply(v) == 1.0) as u32;
        }
        assert!((400..600).contains(&at_bound_clip), "{at_bound_clip}");
        assert_eq!(at_bound_reflect, 0);
    }

    #[test]
    fn sigma_schedule_is_linear_then_flat() {
        let c = config(NoiseProcess::Gaussian, 0.5, 0.1, 100);
        assert_eq!(c.sigma_at(0), 0.5);
        assert!((c.sigma_at(50) - 0.3).abs() < 1e-12);
        assert_eq!(c.sigma_at(100), 0.1);
        assert_eq!(c.sigma_at(10_000), 0.1);
        assert_eq!(config(NoiseProcess::Gaussian, 0.5, 0.1, 0).sigma_at(0), 0.1, "no decay: sigma_end from the start");
    }

    /// Lag-1 autocorrelation of the noise added to a zero action.
    fn lag1_autocorrelation(process: NoiseProcess) -> f64 {
        let mut n = Noise::new(config(process, 0.05, 0.05, 0), 1, crate::rng::stream(0, crate::rng::Purpose::LearnerNoise, 0));
        let xs: Vec<f64> = (0..20_000)
            .map(|_| {
                let mut a = [0.0f32];
                n.perturb(&mut a);
                a[0] as f64
            })
            .collect();
        let mean = xs.iter().sum::<f64>() / xs.len() as f64;
        let var: f64 = xs.iter().map(|x| (x - mean) * (x - mean)).sum();
        let cov: f64 = xs.windows(2).map(|w| (w[0] - mean) * (w[1] - mean)).sum();
        cov / var
    }

    #[test]
    fn ou_noise_is_correlated_in_time_and_gaussian_noise_is_not() {
        // OU with theta dt = 0.15 * 0.1 has lag-1 correlation 1 - theta dt = 0.985.
        let ou = lag1_autocorrelation(NoiseProcess::OrnsteinUhlenbeck { theta: 0.15, dt: 0.1 });
        let gauss = lag1_autocorrelation(NoiseProcess::Gaussian);
        assert!((ou - 0.985).abs() < 0.02, "OU lag-1 correlation {ou}");
        assert!(gauss.abs() < 0.03, "Gaussian lag-1 correlation {gauss}");
    }

    #[test]
    fn reset_restarts_the_ou_process_from_zero() {
        let ou = NoiseProcess::OrnsteinUhlenbeck { theta: 0.15, dt: 0.01 };
        let mut n = Noise::new(config(ou, 0.3, 0.3, 0), 1, crate::rng::stream(0, crate::rng::Purpose::LearnerNoise, 0));
        let mut fresh = n.clone();
        let mut a = [0.0f32];
        for _ in 0..50 {
            n.perturb(&mut a);
        }
        n.reset();
        // After a reset the next sample is one OU step from 0: the same size
        // as a fresh process's first step (sigma sqrt(dt) |N|), far below the
        // drifted state's.
        let (mut x, mut y) = ([0.0f32], [0.0f32]);
        n.perturb(&mut x);
        fresh.perturb(&mut y);
        assert!(x[0].abs() < 4.0 * 0.3 * 0.1 && y[0].abs() < 4.0 * 0.3 * 0.1, "{x:?} {y:?}");
    }
}
