//! Finite-difference gradient checks against an f64 reference network.

use super::*;
use crate::rng::{self, Purpose};

/// f64 forward of `net` with parameters `p` (same layout) on `x`.
fn ref_forward(net: &Mlp, p: &[f64], x: &[f64], batch: usize) -> Vec<f64> {
    let sizes = net.sizes();
    let nl = sizes.len() - 1;
    let mut cur = x.to_vec();
    for l in 0..nl {
        let (ni, no) = (sizes[l], sizes[l + 1]);
        let o = net.layer_offset(l);
        let mut y = vec![0.0; batch * no];
        for r in 0..batch {
            for j in 0..no {
                let mut s = p[o + ni * no + j];
                for k in 0..ni {
                    s += cur[r * ni + k] * p[o + k * no + j];
                }
                y[r * no + j] = if l + 1 < nl {
                    s.max(0.0)
                } else {
                    match net.out_act() {
                        Activation::Identity => s,
                        Activation::Tanh => libm::tanh(s),
                        Activation::Relu => s.max(0.0),
                    }
                };
            }
        }
        cur = y;
    }
    cur
}

fn ref_loss(net: &Mlp, p: &[f64], x: &[f64], batch: usize, c: &[f64]) -> f64 {
    ref_forward(net, p, x, batch).iter().zip(c).map(|(y, c)| y * c).sum()
}

struct Case {
    net: Mlp,
    x: Vec<f32>,
    c: Vec<f32>,
    batch: usize,
}

fn case(sizes: &[usize], act: Activation, batch: usize, seed: u64) -> Case {
    let mut r = rng::stream(seed, Purpose::LearnerInit, 99);
    let mut net = Mlp::new(sizes, act, &mut r);
    // Larger final layer than DDPG's 3e-3 so gradients are well above noise.
    let nl = net.n_layers();
    let o = net.layer_offset(nl - 1);
    for v in &mut net.params_mut()[o..] {
        *v = rng::uniform(&mut r, -0.5, 0.5) as f32;
    }
    let x = (0..batch * sizes[0]).map(|_| rng::uniform(&mut r, -1.0, 1.0) as f32).collect();
    let c = (0..batch * net.out_dim()).map(|_| rng::uniform(&mut r, -1.0, 1.0) as f32).collect();
    Case { net, x, c, batch }
}

fn close(a: f64, n: f64, scale: f64) -> bool {
    (a - n).abs() <= 2e-3 * n.abs() + 1e-4 * scale
}

/// Checks parameter gradients and input gradients against central
/// differences of the f64 reference.
fn check(case: &Case) {
    let Case { net, x, c, batch } = case;
    let batch = *batch;
    let mut cache = MlpCache::new(net, batch);
    let mut grads = MlpGrads::new(net, batch);
    let y = net.forward(x, batch, &mut cache).to_vec();
    let p64: Vec<f64> = net.params().iter().map(|&v| v as f64).collect();
    let x64: Vec<f64> = x.iter().map(|&v| v as f64).collect();
    let c64: Vec<f64> = c.iter().map(|&v| v as f64).collect();
    // forward agrees with the reference
    let yr = ref_forward(net, &p64, &x64, batch);
    for (a, b) in y.iter().zip(&yr) {
        assert!((*a as f64 - b).abs() < 1e-4, "forward {a} vs {b}");
    }
    let mut dx = vec![0.0f32; x.len()];
    net.backward(&cache, c, &mut grads, Some(&mut dx));
    let h = 1e-6;
    let gscale = grads.g.iter().fold(0.0f64, |m, &g| m.max((g as f64).abs()));
    for i in 0..p64.len() {
        let mut pp = p64.clone();
        pp[i] += h;
        let lp = ref_loss(net, &pp, &x64, batch, &c64);
        pp[i] -= 2.0 * h;
        let lm = ref_loss(net, &pp, &x64, batch, &c64);
        let num = (lp - lm) / (2.0 * h);
        assert!(close(grads.g[i] as f64, num, gscale), "param {i}: analytic {} numeric {num}", grads.g[i]);
    }
    let xscale = dx.iter().fold(0.0f64, |m, &g| m.max((g as f64).abs()));
    for i in 0..x64.len() {
        let mut xx = x64.clone();
        xx[i] += h;
        let lp = ref_loss(net, &p64, &xx, batch, &c64);
        xx[i] -= 2.0 * h;
        let lm = ref_loss(net, &p64, &xx, batch, &c64);
        let num = (lp - lm) / (2.0 * h);
        assert!(close(dx[i] as f64, num, xscale), "input {i}: analytic {} numeric {num}", dx[i]);
    }
    // backward_input on a column range matches the full input gradient, and
    // leaves parameter gradients alone.
    let nin = net.in_dim();
    let cols = nin / 2..nin;
    let w = cols.len();
    let mut dxs = vec![0.0f32; batch * w];
    let before = grads.g.clone();
    net.backward_input(&cache, c, &mut grads, cols.clone(), &mut dxs);
    assert_eq!(before, grads.g);
    for r in 0..batch {
        for (q, k) in cols.clone().enumerate() {
            assert_eq!(dxs[r * w + q].to_bits(), dx[r * nin + k].to_bits());
        }
    }
}

#[test]
fn dense_layer_gradients() {
    check(&case(&[5, 7], Activation::Identity, 3, 1));
}

#[test]
fn relu_gradients() {
    check(&case(&[4, 9, 3], Activation::Identity, 5, 2));
}

#[test]
fn tanh_gradients() {
    check(&case(&[4, 6, 3], Activation::Tanh, 5, 3));
}

#[test]
fn critic_mlp_gradients_and_dq_da() {
    // critic input = [obs 6, own action 2, others 4] -> Q; dQ/da = columns 6..8
    let cs = case(&[12, 64, 64, 64, 1], Activation::Identity, 6, 4);
    check(&cs);
    let mut cache = MlpCache::new(&cs.net, cs.batch);
    let mut grads = MlpGrads::new(&cs.net, cs.batch);
    cs.net.forward(&cs.x, cs.batch, &mut cache);
    let ones = vec![1.0f32; cs.batch];
    let mut dqda = vec![0.0f32; cs.batch * 2];
    cs.net.backward_input(&cache, &ones, &mut grads, 6..8, &mut dqda);
    let p64: Vec<f64> = cs.net.params().iter().map(|&v| v as f64).collect();
    let x64: Vec<f64> = cs.x.iter().map(|&v| v as f64).collect();
    let h = 1e-6;
    for r in 0..cs.batch {
        for a in 0..2 {
            let mut xx = x64.clone();
            xx[r * 12 + 6 + a] += h;
            let qp = ref_forward(&cs.net, &p64, &xx, cs.batch)[r];
            xx[r * 12 + 6 + a] -= 2.0 * h;
            let qm = ref_forward(&cs.net, &p64, &xx, cs.batch)[r];
            let num = (qp - qm) / (2.0 * h);
            assert!(close(dqda[r * 2 + a] as f64, num, 1.0), "dQ/da {} vs {num}", dqda[r * 2 + a]);
        }
    }
}

#[test]
fn actor_mlp_gradients() {
    check(&case(&[7, 16, 16, 2], Activation::Tanh, 4, 5));
}

/// Polyak averaging, t <- tau o + (1 - tau) t, by its properties: tau = 1
/// copies the online network and tau = 0 keeps the target (bit for bit), a
/// target equal to the online network stays put, hand values for tau = 1/4,
/// and k repeated updates shrink the gap by exactly (1 - tau)^k without ever
/// overshooting. The vectorised pass over a long slice gives the bits of
/// one-element calls (its scalar tail).
#[test]
fn soft_update_limits_fixed_point_contraction_and_hand_values() {
    let mut r = rng::stream(3, Purpose::LearnerInit, 0);
    let mut u = |k: usize| (0..k).map(|_| rng::uniform(&mut r, -1.0, 1.0) as f32).collect::<Vec<f32>>();
    let (online, t0) = (u(37), u(37));
    let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    let mut t = t0.clone();
    soft_update(&mut t, &online, 1.0);
    assert_eq!(bits(&t), bits(&online), "tau = 1 copies");
    let mut t = t0.clone();
    soft_update(&mut t, &online, 0.0);
    assert_eq!(bits(&t), bits(&t0), "tau = 0 keeps");
    let mut t = online.clone();
    soft_update(&mut t, &online, 0.3);
    for (a, b) in t.iter().zip(&online) {
        assert!((a - b).abs() <= 4e-7 * b.abs().max(1.0), "a target equal to the online net moved: {a} vs {b}");
    }
    // 1/4 of the way from 1 to 3 is 1.5; from 2 to -2 it is 1.
    let mut t = vec![1.0f32, 2.0];
    soft_update(&mut t, &[3.0, -2.0], 0.25);
    assert_eq!(t, vec![1.5, 1.0]);
    // Contraction toward a fixed online net.
    let tau = 0.05f32;
    let mut t = t0.clone();
    for k in 1..=60 {
        soft_update(&mut t, &online, tau);
        let shrink = (1.0 - tau as f64).powi(k);
        for i in 0..t.len() {
            let (gap0, gap) = (t0[i] as f64 - online[i] as f64, t[i] as f64 - online[i] as f64);
            assert!((gap - shrink * gap0).abs() <= 1e-5, "step {k}, element {i}: gap {gap}, expected {}", shrink * gap0);
            assert!(gap * gap0 >= 0.0, "step {k}, element {i}: overshot the online value");
        }
    }
    // Wide pass versus one element at a time.
    let mut wide = t0.clone();
    soft_update(&mut wide, &online, 0.01);
    let mut single = t0.clone();
    for i in 0..single.len() {
        soft_update(&mut single[i..i + 1], &online[i..i + 1], 0.01);
    }
    assert_eq!(bits(&wide), bits(&single));
}

/// The fused Adam + soft-update pass gives the bits of the two passes.
#[test]
fn adam_step_with_target_equals_step_then_soft_update() {
    let n = 37;
    let mut r = rng::stream(2, Purpose::LearnerInit, 0);
    let mut u = |k: usize| (0..k).map(|_| rng::uniform(&mut r, -1.0, 1.0) as f32).collect::<Vec<f32>>();
    let (p0, t0) = (u(n), u(n));
    let (mut p1, mut t1, mut p2, mut t2) = (p0.clone(), t0.clone(), p0, t0);
    let (mut a1, mut a2) = (Adam::new(n, AdamConfig::default()), Adam::new(n, AdamConfig::default()));
    for _ in 0..5 {
        let g = u(n);
        a1.step(&mut p1, &g);
        soft_update(&mut t1, &p1, 0.01);
        a2.step_with_target(&mut p2, &g, &mut t2, 0.01);
    }
    assert_eq!(p1, p2);
    assert_eq!(t1, t2);
    assert_eq!(a1, a2);
}

#[test]
fn init_is_within_documented_bounds_and_seeded() {
    let mut r = rng::stream(0, Purpose::LearnerInit, 0);
    let net = Mlp::new(&[16, 64, 2], Activation::Tanh, &mut r);
    let mut r2 = rng::stream(0, Purpose::LearnerInit, 0);
    assert_eq!(net, Mlp::new(&[16, 64, 2], Activation::Tanh, &mut r2));
    let o1 = net.layer_offset(1);
    assert!(net.params()[..o1].iter().all(|v| v.abs() <= 0.25));
    assert!(net.params()[..o1].iter().any(|v| v.abs() > 0.2));
    assert!(net.params()[o1..].iter().all(|v| v.abs() <= 3e-3));
}

/// Reading the input in place (a prefix of wider rows) gives the same bits
/// as the copying forward and backward passes.
#[test]
fn forward_rows_reads_a_prefix_in_place_with_identical_bits() {
    let cs = case(&[5, 8, 8, 2], Activation::Tanh, 6, 4);
    let (n, ld, batch) = (5, 9, cs.batch);
    let wide: Vec<f32> = (0..batch * ld).map(|i| if i % ld < n { cs.x[i / ld * n + i % ld] } else { 7.0 }).collect();
    let (mut c1, mut c2) = (MlpCache::new(&cs.net, batch), MlpCache::new(&cs.net, batch));
    let y1 = cs.net.forward(&cs.x, batch, &mut c1).to_vec();
    let y2 = cs.net.forward_rows(Rows { data: &wide, ld }, batch, &mut c2).to_vec();
    assert_eq!(y1, y2);
    let (mut g1, mut g2) = (MlpGrads::new(&cs.net, batch), MlpGrads::new(&cs.net, batch));
    let (mut dx1, mut dx2) = (vec![0.0; batch * n], vec![0.0; batch * n]);
    cs.net.backward(&c1, &cs.c, &mut g1, Some(&mut dx1));
    cs.net.backward_rows(&c2, Rows { data: &wide, ld }, &cs.c, &mut g2, Some(&mut dx2));
    assert_eq!(g1.g, g2.g);
    assert_eq!(dx1, dx2);
}

#[test]
#[should_panic(expected = "backward_rows")]
fn backward_after_forward_rows_is_refused() {
    let cs = case(&[3, 4, 1], Activation::Identity, 2, 5);
    let mut c = MlpCache::new(&cs.net, 2);
    cs.net.forward_rows(Rows { data: &cs.x, ld: 3 }, 2, &mut c);
    cs.net.backward(&c, &cs.c, &mut MlpGrads::new(&cs.net, 2), None);
}


/// f64 reference of the output layer's pre-activation (the last layer
/// without its activation).
fn ref_preact(net: &Mlp, p: &[f64], x: &[f64], batch: usize) -> Vec<f64> {
    let mut lin = Mlp::zeros(net.sizes(), Activation::Identity);
    lin.params_mut().copy_from_slice(net.params());
    ref_forward(&lin, p, x, batch)
}

#[test]
fn preactivation_penalty_gradient_matches_finite_differences() {
    // Loss = sum c * tanh(z) + lam * sum z^2 on a Tanh network; the penalty
    // enters backward as dz_extra = 2 lam z after tanh's derivative.
    let Case { net, x, c, batch } = case(&[3, 6, 2], Activation::Tanh, 4, 11);
    let lam = 0.3f64;
    let mut cache = MlpCache::new(&net, batch);
    net.forward_rows(Rows { data: &x, ld: 3 }, batch, &mut cache);
    let z = cache.pre_activation().to_vec();
    let p64: Vec<f64> = net.params().iter().map(|&v| v as f64).collect();
    let x64: Vec<f64> = x.iter().map(|&v| v as f64).collect();
    let c64: Vec<f64> = c.iter().map(|&v| v as f64).collect();
    for (a, b) in z.iter().zip(ref_preact(&net, &p64, &x64, batch)) {
        assert!((*a as f64 - b).abs() < 1e-5, "kept pre-activation {a} vs {b}");
    }
    let extra: Vec<f32> = z.iter().map(|&z| (2.0 * lam) as f32 * z).collect();
    let mut grads = MlpGrads::new(&net, batch);
    net.backward_rows_with_preact(&cache, Rows { data: &x, ld: 3 }, &c, &extra, &mut grads);
    let loss = |p: &[f64]| ref_loss(&net, p, &x64, batch, &c64) + lam * ref_preact(&net, p, &x64, batch).iter().map(|z| z * z).sum::<f64>();
    let gscale = grads.g.iter().fold(0.0f64, |m, &g| m.max((g as f64).abs()));
    let h = 1e-6;
    for i in 0..p64.len() {
        let mut pp = p64.clone();
        pp[i] += h;
        let lp = loss(&pp);
        pp[i] -= 2.0 * h;
        let num = (lp - loss(&pp)) / (2.0 * h);
        assert!(close(grads.g[i] as f64, num, gscale), "param {i}: analytic {} numeric {num}", grads.g[i]);
    }
    // Without the extra term, backward_rows_with_preact is backward_rows.
    let mut plain = MlpGrads::new(&net, batch);
    net.backward_rows(&cache, Rows { data: &x, ld: 3 }, &c, &mut plain, None);
    let mut zero = MlpGrads::new(&net, batch);
    net.backward_rows_with_preact(&cache, Rows { data: &x, ld: 3 }, &c, &vec![0.0; z.len()], &mut zero);
    assert_eq!(plain.g, zero.g);
}
