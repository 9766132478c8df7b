//! How fast the environment alone steps: the `env alone` column of
//! `encircle bench`, beside the learner updates that dominate training.

use crate::env::{observation_dims, Env};
use crate::math::Vec2;
use crate::rng::{env_stream, uniform};
use crate::spec::Spec;
use std::time::Instant;

/// Env-steps per second of [`Env`] on `spec` (its training motion) for
/// about `seconds`: uniform random actions in the unit square drawn before
/// timing, every agent's observation written after each step (what the
/// learners read), a reset whenever an episode ends. `None` if the spec's
/// spawn fails.
pub fn env_steps_per_sec(spec: &Spec, seconds: f64) -> Option<f64> {
    let mut env = Env::training(spec, env_stream(spec.seed));
    env.reset().ok()?;
    let agents = env.agents();
    let n = spec.world.robots;
    let mut rng = env_stream(spec.seed.wrapping_add(1));
    let pool: Vec<[f32; 2]> = (0..4096 * agents).map(|_| [uniform(&mut rng, -1.0, 1.0) as f32, uniform(&mut rng, -1.0, 1.0) as f32]).collect();
    let mut obs: Vec<Vec<f32>> = observation_dims(spec).into_iter().map(|d| vec![0.0; d]).collect();
    let mut accels = vec![Vec2::zeros(); n];
    let (start, mut steps, mut k) = (Instant::now(), 0u64, 0usize);
    while steps % 256 != 0 || start.elapsed().as_secs_f64() < seconds {
        for (i, a) in accels.iter_mut().enumerate() {
            *a = env.accel(i, &pool[(k + i) % pool.len()]);
        }
        let target = env.accel(n, &pool[(k + n) % pool.len()]);
        k = (k + agents) % pool.len();
        let o = env.step(&accels, target).ok()?;
        for (i, ob) in obs.iter_mut().enumerate() {
            env.observe(i, ob);
        }
        if o.terminated || o.truncated {
            env.reset().ok()?;
        }
        steps += 1;
    }
    Some(steps as f64 / start.elapsed().as_secs_f64())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_task_steps_and_an_impossible_spawn_gives_none() {
        let spec = Spec::default();
        let rate = env_steps_per_sec(&spec, 0.01).expect("the default spec spawns");
        assert!(rate.is_finite() && rate > 0.0, "{rate}");
        let mut crowded = Spec::default();
        crowded.world.robots = 400;
        assert_eq!(env_steps_per_sec(&crowded, 0.01), None, "400 robots do not fit the 2 m arena");
    }
}
