//! Update-throughput benchmark: how many "env steps" (one DDPG update of
//! every learner) per second the learners sustain.

use crate::nn::kernels::{ALayout, Epilogue, GemmShape, Matrix, MatrixMut, Operands, Strided, gemm, record_calls};
use crate::rl::ddpg::{DdpgAgent, DdpgConfig};
use crate::rl::learner::{AgentDims, PeerTargets};
use crate::rl::pool::UpdatePool;
use crate::rl::replay::Transition;
use crate::rng;
use serde::Serialize;
use std::collections::BTreeMap;
use std::time::Instant;

#[derive(Clone, Debug, Serialize)]
pub struct BenchReport {
    pub n_agents: usize,
    pub obs_dim: usize,
    pub act_dim: usize,
    pub others_act_dim: usize,
    pub batch: usize,
    pub hidden: Vec<usize>,
    pub threads: usize,
    /// Timed env steps (after warm-up).
    pub env_steps: u64,
    pub seconds: f64,
    pub env_steps_per_sec: f64,
    /// Updates per second of each learner (= env steps/s).
    pub updates_per_sec_per_learner: f64,
    pub updates_per_sec_total: f64,
    /// Analytic FLOPs (multiply + add = 2) of one update, see [`update_flops`].
    pub flops_per_update: f64,
    pub gflops: f64,
}

/// Multiply-accumulates of one dense layer pass per sample.
fn macs(sizes: &[usize]) -> (f64, Vec<f64>) {
    let per: Vec<f64> = sizes.windows(2).map(|w| (w[0] * w[1]) as f64).collect();
    (per.iter().sum(), per)
}

/// Analytic FLOPs of one [`DdpgAgent::update`] (2 FLOPs per
/// multiply-accumulate; element-wise work, Adam and soft updates ignored):
/// per sample, forward passes of target actor, target critic, critic,
/// actor, critic (again) cost `2 * in * out` per layer each; the critic
/// backward costs `2 * in * out` for dW plus `2 * in * out` for dx on every
/// layer but the first; the dQ/da pass costs dx on every layer but only
/// `act_dim` input columns on the first; the actor backward costs dW on
/// every layer plus dx on every layer but the first. A centralised critic
/// adds one forward pass of each peer's target actor (peers of this
/// learner's shape: `others_act_dim / act_dim` of them).
pub fn update_flops(dims: AgentDims, hidden: &[usize], batch: usize) -> f64 {
    let mut a = vec![dims.obs_dim];
    a.extend_from_slice(hidden);
    a.push(dims.act_dim);
    let peers = dims.others_act_dim / dims.act_dim;
    let peer_fwd = if peers == 0 { 0.0 } else { peers as f64 * macs(&[&[dims.others_obs_dim / peers][..], hidden, &[dims.act_dim]].concat()).0 };
    let mut c = vec![dims.obs_dim + dims.act_dim + dims.others_act_dim];
    c.extend_from_slice(hidden);
    c.push(1);
    let (fa, pa) = macs(&a);
    let (fc, pc) = macs(&c);
    let fwd = 2.0 * fa + 3.0 * fc + peer_fwd;
    let critic_bwd = fc + (fc - pc[0]);
    let dqda = (fc - pc[0]) + (c[1] * dims.act_dim) as f64;
    let actor_bwd = fa + (fa - pa[0]);
    2.0 * batch as f64 * (fwd + critic_bwd + dqda + actor_bwd)
}

/// The learners' dimensions: with `others_act_dim > 0` a centralised
/// critic over `others_act_dim / act_dim` peers of the same shape.
fn bench_dims(obs_dim: usize, act_dim: usize, others_act_dim: usize) -> AgentDims {
    AgentDims { obs_dim, act_dim, others_act_dim, others_obs_dim: obs_dim * (others_act_dim / act_dim) }
}

/// Target actors of `peers` learners of `dims`' shape, as the pool hands a
/// centralised critic (random networks: the bench times, it does not learn).
fn peer_actors(dims: AgentDims, config: &DdpgConfig, peers: usize) -> Vec<crate::nn::Mlp> {
    (0..peers as u32).map(|j| DdpgAgent::new(dims, config, rng::learner_streams(54321, j), j).actor_target().clone()).collect()
}

/// `n` learners (hidden `[64, 64, 64]`, batch `batch`) whose replay buffers
/// hold `batch.max(1000)` random transitions each, ready to update.
fn filled_agents(n: usize, dims: AgentDims, batch: usize) -> (DdpgConfig, Vec<DdpgAgent>) {
    let fill = batch.max(1000);
    // The default spec's learner, with the benchmark's batch and a buffer of `fill`.
    let learner = crate::spec::LearnerSpec { batch_size: batch, buffer_capacity: fill, warmup: Some(fill), ..Default::default() };
    let config = DdpgConfig::from_learner_spec(&learner, 0.1);
    let mut agents: Vec<DdpgAgent> = (0..n as u32).map(|i| DdpgAgent::new(dims, &config, rng::learner_streams(12345, i), i)).collect();
    let mut r = rng::env_stream(12345);
    let mut u = |n: usize| (0..n).map(|_| rng::uniform(&mut r, -1.0, 1.0) as f32).collect::<Vec<f32>>();
    let AgentDims { obs_dim, act_dim, others_act_dim, others_obs_dim } = dims;
    for a in agents.iter_mut() {
        for _ in 0..fill {
            let (o, ac, ot, no, nt, rw) = (u(obs_dim), u(act_dim), u(others_act_dim), u(obs_dim), u(others_obs_dim), u(1));
            a.remember(&Transition {
                obs: &o,
                action: &ac,
                others_action: &ot,
                reward: rw[0],
                next_obs: &no,
                others_next_obs: &nt,
                terminated: false,
                truncated: false,
            });
        }
    }
    (config, agents)
}

/// One distinct matrix-kernel call of an update and its speed alone.
#[derive(Clone, Debug)]
pub struct KernelRow {
    pub shape: GemmShape,
    /// How often one update makes this call.
    pub calls: usize,
    /// Best time per call over repeated runs on warm caches, in µs.
    pub micros: f64,
}

impl KernelRow {
    pub fn flops(&self) -> f64 {
        2.0 * (self.shape.rows * self.shape.cols * self.shape.kdim) as f64
    }
}

/// Every kernel call of one real update (recorded, not listed by hand),
/// grouped by shape, each timed alone on this thread for a share of
/// `seconds`.
pub fn kernel_table(obs_dim: usize, act_dim: usize, others_act_dim: usize, batch: usize, seconds: f64) -> Vec<KernelRow> {
    let dims = bench_dims(obs_dim, act_dim, others_act_dim);
    let (config, mut agents) = filled_agents(1, dims, batch);
    // Learner 0 and, for a centralised critic, its peers 1.. (learner 0 is
    // skipped as its own peer).
    let peers = peer_actors(dims, &config, 1 + others_act_dim / act_dim);
    let peers = PeerTargets::new(if others_act_dim == 0 { &[] } else { &peers });
    let agent = &mut agents[0];
    let calls = record_calls(|| {
        agent.update_with(&peers).expect("bench update");
    });
    let mut counts: BTreeMap<GemmShape, usize> = BTreeMap::new();
    for c in calls {
        *counts.entry(c).or_default() += 1;
    }
    let budget = seconds / counts.len().max(1) as f64;
    counts.into_iter().map(|(shape, calls)| KernelRow { shape, calls, micros: time_call(shape, budget) }).collect()
}

/// Best µs per call of `shape` on synthetic operands of its layout.
fn time_call(shape: GemmShape, budget: f64) -> f64 {
    let GemmShape { rows, cols, kdim, a_layout, init, epilogue } = shape;
    let fill = |n: usize| (0..n).map(|i| ((i * 37 % 101) as f32 - 50.0) * 0.01).collect::<Vec<f32>>();
    let (a, rs, ts) = match a_layout {
        ALayout::RowMajor => (fill(rows * kdim), kdim, 1),
        ALayout::ColumnMajor => (fill(rows * kdim), 1, rows),
        ALayout::Ones => (vec![1.0], 0, 0),
    };
    let (b, bias, mask) = (fill(kdim * cols), fill(cols), fill(rows * cols));
    let mut c = vec![0.0f32; rows * cols];
    let epi = match epilogue {
        "relu" => Epilogue::Relu,
        "mask" => Epilogue::PositiveMask { y: &mask, ld: cols },
        _ => Epilogue::Store,
    };
    let (a, b, init) = (Strided { data: &a, rs, ts }, Matrix { data: &b, ld: cols }, init.then_some(&bias[..]));
    let op = Operands { rows, cols, kdim, a, b, init, epi };
    let mut run = || {
        gemm(op, MatrixMut { data: &mut c, ld: cols });
        std::hint::black_box(&mut c);
    };
    let start = Instant::now();
    let mut best = f64::INFINITY;
    let reps = 50;
    while best.is_infinite() || start.elapsed().as_secs_f64() < budget {
        let t = Instant::now();
        for _ in 0..reps {
            run();
        }
        best = best.min(t.elapsed().as_secs_f64() / reps as f64);
    }
    best * 1e6
}

/// Builds `n_agents` learners (hidden `[64, 64, 64]`, batch `batch`), fills
/// each replay buffer with `batch_size.max(1000)` random transitions, warms
/// up for ~10% of `seconds` (at least 20 steps), then times whole env steps
/// (`UpdatePool::update_all` once) for `seconds`. With `others_act_dim > 0`
/// the learners are one team of centralised critics (`others_act_dim`
/// must then be `act_dim * (n_agents - 1)`).
pub fn bench_updates(
    n_agents: usize,
    obs_dim: usize,
    act_dim: usize,
    others_act_dim: usize,
    batch: usize,
    threads: usize,
    seconds: f64,
) -> BenchReport {
    let dims = bench_dims(obs_dim, act_dim, others_act_dim);
    let (config, mut agents) = filled_agents(n_agents, dims, batch);
    let peers = if others_act_dim == 0 { 0 } else { n_agents };
    let mut pool = UpdatePool::new(threads);
    let warm = Instant::now();
    let mut n = 0;
    while n < 20 || warm.elapsed().as_secs_f64() < 0.1 * seconds {
        pool.update_all(&mut agents, peers).expect("bench update");
        n += 1;
    }
    let t0 = Instant::now();
    let mut steps = 0u64;
    loop {
        pool.update_all(&mut agents, peers).expect("bench update");
        steps += 1;
        if t0.elapsed().as_secs_f64() >= seconds {
            break;
        }
    }
    let secs = t0.elapsed().as_secs_f64();
    let fpu = update_flops(dims, &config.hidden, batch);
    let sps = steps as f64 / secs;
    BenchReport {
        n_agents,
        obs_dim,
        act_dim,
        others_act_dim,
        batch,
        hidden: config.hidden.clone(),
        threads,
        env_steps: steps,
        seconds: secs,
        env_steps_per_sec: sps,
        updates_per_sec_per_learner: sps,
        updates_per_sec_total: sps * n_agents as f64,
        flops_per_update: fpu,
        gflops: sps * n_agents as f64 * fpu * 1e-9,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The analytic count behind the GFLOP/s column is exactly the work of
    /// the kernel calls one update really makes (bias rows aside), so the
    /// table cannot drift from the code.
    #[test]
    fn analytic_flops_match_the_recorded_kernel_calls() {
        // A centralised critic over three peers: their target actors'
        // forward passes count too.
        let dims = bench_dims(31, 2, 6);
        let (config, mut agents) = filled_agents(1, dims, 16);
        let peers = peer_actors(dims, &config, 4);
        let calls = record_calls(|| {
            agents[0].update_with(&PeerTargets::new(&peers)).unwrap();
        });
        let recorded: f64 = calls
            .iter()
            .filter(|c| c.a_layout != ALayout::Ones)
            .map(|c| 2.0 * (c.rows * c.cols * c.kdim) as f64)
            .sum();
        assert_eq!(recorded, update_flops(dims, &config.hidden, 16));
        // One bias row per layer of each network's backward pass.
        assert_eq!(calls.iter().filter(|c| c.a_layout == ALayout::Ones).count(), 8);
    }
}
