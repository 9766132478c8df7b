//! Adam (Kingma & Ba 2015) with per-parameter f32 state.
//!
//! Update for step `t = 1, 2, ...` (PyTorch's formulation):
//! `m = b1 m + (1-b1) g`, `v = b2 v + (1-b2) g^2`,
//! `p -= (lr / (1 - b1^t)) * m / (sqrt(v) / sqrt(1 - b2^t) + eps)`.
//! `b1^t` and `b2^t` are kept as running f64 products (no `powf`).

use serde::{Deserialize, Serialize};
use crate::nn::kernels::on_widest;
use crate::nn::mlp::soft_blend;

/// Adam hyperparameters.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AdamConfig {
    /// Learning rate (default 1e-3).
    pub lr: f32,
    /// First-moment decay (default 0.9).
    pub beta1: f32,
    /// Second-moment decay (default 0.999).
    pub beta2: f32,
    /// Denominator offset (default 1e-8).
    pub eps: f32,
}

impl Default for AdamConfig {
    fn default() -> Self {
        AdamConfig { lr: 1e-3, beta1: 0.9, beta2: 0.999, eps: 1e-8 }
    }
}

/// Adam optimiser state for one flat parameter vector.
#[derive(Clone, Debug, PartialEq)]
pub struct Adam {
    pub config: AdamConfig,
    m: Vec<f32>,
    v: Vec<f32>,
    t: u64,
    b1_pow: f64,
    b2_pow: f64,
}

impl Adam {
    pub fn new(n_params: usize, config: AdamConfig) -> Self {
        Adam { config, m: vec![0.0; n_params], v: vec![0.0; n_params], t: 0, b1_pow: 1.0, b2_pow: 1.0 }
    }

    /// Steps taken so far.
    pub fn steps(&self) -> u64 {
        self.t
    }

    /// One step on `params` with gradient `grads` (same length).
    pub fn step(&mut self, params: &mut [f32], grads: &[f32]) {
        let k = self.advance(params.len(), grads.len());
        let (ms, vs) = (&mut self.m, &mut self.v);
        on_widest(
            #[inline(always)]
            || {
                for (((p, &g), m), v) in params.iter_mut().zip(grads).zip(ms.iter_mut()).zip(vs.iter_mut()) {
                    *p = k.update(*p, g, m, v);
                }
            },
        );
    }

    /// [`step`](Self::step), then the soft target update
    /// `θ' ← τθ + (1−τ)θ'` of `target` from the new parameters in the same
    /// pass over memory, with the arithmetic of [`crate::nn::soft_update`]
    /// (both call [`soft_blend`]).
    pub fn step_with_target(&mut self, params: &mut [f32], grads: &[f32], target: &mut [f32], tau: f32) {
        assert_eq!(target.len(), params.len());
        let k = self.advance(params.len(), grads.len());
        let keep = 1.0 - tau;
        let (ms, vs) = (&mut self.m, &mut self.v);
        on_widest(
            #[inline(always)]
            || {
                let moments = ms.iter_mut().zip(vs.iter_mut());
                for (((p, &g), (m, v)), t) in params.iter_mut().zip(grads).zip(moments).zip(target.iter_mut()) {
                    *p = k.update(*p, g, m, v);
                    *t = soft_blend(*t, *p, tau, keep);
                }
            },
        );
    }

    /// Counts the step and returns its coefficients.
    fn advance(&mut self, n_params: usize, n_grads: usize) -> StepCoefficients {
        assert_eq!(n_params, self.m.len());
        assert_eq!(n_grads, self.m.len());
        let c = self.config;
        self.t += 1;
        self.b1_pow *= c.beta1 as f64;
        self.b2_pow *= c.beta2 as f64;
        StepCoefficients {
            b1: c.beta1,
            b2: c.beta2,
            nb1: 1.0 - c.beta1,
            nb2: 1.0 - c.beta2,
            eps: c.eps,
            step: (c.lr as f64 / (1.0 - self.b1_pow)) as f32,
            inv_sqrt_bc2: (1.0 / (1.0 - self.b2_pow).sqrt()) as f32,
        }
    }

    /// Appends the moments, step count and bias-correction powers.
    pub fn write_state(&self, w: &mut crate::codec::Writer) {
        w.tag(b"ADAM");
        w.f32s(&self.m);
        w.f32s(&self.v);
        w.u64(self.t);
        w.f64(self.b1_pow);
        w.f64(self.b2_pow);
    }

    /// Restores what [`write_state`](Self::write_state) wrote (same size).
    pub fn read_state(&mut self, r: &mut crate::codec::Reader<'_>) -> Result<(), crate::codec::DecodeError> {
        r.tag(b"ADAM")?;
        r.f32s_into("Adam first moments", &mut self.m)?;
        r.f32s_into("Adam second moments", &mut self.v)?;
        self.t = r.u64("Adam step count")?;
        self.b1_pow = r.f64("Adam beta1 power")?;
        self.b2_pow = r.f64("Adam beta2 power")?;
        Ok(())
    }

    /// Moment vectors and step count (for checkpoints).
    pub fn state(&self) -> (&[f32], &[f32], u64) {
        (&self.m, &self.v, self.t)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn first_step_moves_by_lr_against_gradient_sign() {
        let mut a = Adam::new(3, AdamConfig::default());
        let mut p = vec![1.0f32, 1.0, 1.0];
        a.step(&mut p, &[0.5, -2.0, 0.0]);
        assert!((p[0] - (1.0 - 1e-3)).abs() < 1e-6);
        assert!((p[1] - (1.0 + 1e-3)).abs() < 1e-6);
        assert_eq!(p[2], 1.0);
    }

    #[test]
    fn minimises_a_quadratic() {
        let mut a = Adam::new(2, AdamConfig { lr: 0.05, ..Default::default() });
        let mut p = vec![3.0f32, -2.0];
        for _ in 0..2000 {
            let g = [2.0 * (p[0] - 1.0), 2.0 * (p[1] + 0.5)];
            a.step(&mut p, &g);
        }
        assert!((p[0] - 1.0).abs() < 1e-2 && (p[1] + 0.5).abs() < 1e-2, "{p:?}");
    }
}

/// The per-step constants of one Adam step (f32, as the update uses them).
#[derive(Clone, Copy)]
struct StepCoefficients {
    b1: f32,
    b2: f32,
    nb1: f32,
    nb2: f32,
    eps: f32,
    step: f32,
    inv_sqrt_bc2: f32,
}

impl StepCoefficients {
    /// One parameter: updates its moments and returns the new value.
    #[inline(always)]
    fn update(self, p: f32, g: f32, m: &mut f32, v: &mut f32) -> f32 {
        let mi = self.b1 * *m + self.nb1 * g;
        let vi = self.b2 * *v + self.nb2 * (g * g);
        *m = mi;
        *v = vi;
        p - self.step * mi / (vi.sqrt() * self.inv_sqrt_bc2 + self.eps)
    }
}
