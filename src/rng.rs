//! Named random streams derived from the spec's one `seed`.
//!
//! Every consumer of randomness gets its own `ChaCha8Rng`: the key is the
//! 64-bit spec seed (little-endian in the first 8 bytes of the 32-byte ChaCha
//! key, the rest zero) and the ChaCha *stream* number is
//! `(purpose << 32) | index`, so streams never overlap and adding a consumer
//! never shifts the draws of another. Purposes:
//!
//! | purpose | index | used for |
//! |---|---|---|
//! | `Env` | 0 | arena layout, initial positions, random target motion in training |
//! | `LearnerInit` | learner | network initialisation of learner `index` |
//! | `LearnerNoise` | learner | exploration noise of learner `index` |
//! | `LearnerSampling` | learner | replay minibatch sampling of learner `index` |
//! | `LearnerSmoothing` | learner | TD3's target policy smoothing noise of learner `index` (DDPG draws none) |
//! | `Eval` | episode | evaluation episode layouts (independent of training) |
//! | `Baseline` | episode | baseline controller episodes |
//! | `Bootstrap` | statistic | bootstrap resampling of seeds ([`crate::stats`]); one index per interval a report computes |
//!
//! Learner indices are robot indices `0..n`; the Sim III target learner is `n`.
//! A TD3 learner ([`crate::rl::Td3Agent`]) takes DDPG's three streams as
//! DDPG uses them (its init stream draws the actor, critic 1, then critic
//! 2) and the smoothing stream for its smoothing noise; DDPG leaves that
//! one undrawn.
//! The functions below ([`training_streams`], [`learner_streams`], [`env_stream`], [`eval_stream`],
//! [`baseline_stream`], [`bootstrap_stream`]) are the only place this table is applied; the
//! learners, the world and the loops receive their streams ready-made. A
//! training run derives all of its streams at once ([`training_streams`]),
//! before it builds the environment and the learners.
//! Samplers below use only integer draws, `libm` and fixed formulas, so the
//! values are the same on every machine.

use rand_chacha::ChaCha8Rng;
use rand_core::{Rng, SeedableRng};

pub type Stream = ChaCha8Rng;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u64)]
pub enum Purpose {
    Env = 1,
    LearnerInit = 2,
    LearnerNoise = 3,
    LearnerSampling = 4,
    Eval = 5,
    Baseline = 6,
    Bootstrap = 7,
    LearnerSmoothing = 8,
}

/// The streams of one learner.
#[derive(Clone, Debug)]
pub struct LearnerStreams {
    /// Network initialisation (actor, then critic; targets are copies).
    pub init: Stream,
    /// Exploration noise and warm-up actions.
    pub noise: Stream,
    /// Replay minibatch sampling.
    pub sampling: Stream,
    /// TD3's target policy smoothing noise (DDPG draws none).
    pub smoothing: Stream,
}

/// The streams of learner `index` (robots `0..n`, the Sim III target `n`).
pub fn learner_streams(seed: u64, index: u32) -> LearnerStreams {
    LearnerStreams {
        init: stream(seed, Purpose::LearnerInit, index),
        noise: stream(seed, Purpose::LearnerNoise, index),
        sampling: stream(seed, Purpose::LearnerSampling, index),
        smoothing: stream(seed, Purpose::LearnerSmoothing, index),
    }
}

/// Every stream a training run draws from.
#[derive(Clone, Debug)]
pub struct TrainingStreams {
    /// The environment's ([`env_stream`]).
    pub env: Stream,
    /// Learner `i`'s at index `i` ([`learner_streams`]).
    pub learners: Vec<LearnerStreams>,
}

/// The streams of a training run seeded by `seed` with `learners` learners
/// (robots `0..n`, then the Sim III target): each is the stream its
/// consumer would derive itself, so deriving them together changes no draw.
pub fn training_streams(seed: u64, learners: usize) -> TrainingStreams {
    TrainingStreams { env: env_stream(seed), learners: (0..learners as u32).map(|i| learner_streams(seed, i)).collect() }
}

/// The training environment's stream.
pub fn env_stream(seed: u64) -> Stream {
    stream(seed, Purpose::Env, 0)
}

/// The stream of evaluation episode `episode`.
pub fn eval_stream(seed: u64, episode: u32) -> Stream {
    stream(seed, Purpose::Eval, episode)
}

/// The stream of baseline episode `episode`.
pub fn baseline_stream(seed: u64, episode: u32) -> Stream {
    stream(seed, Purpose::Baseline, episode)
}

/// The stream of bootstrap interval `index` (statistics over seeds; see
/// [`crate::stats::bootstrap`]). `seed` is the report's own seed, not a
/// training seed, so an interval never depends on which runs drew what.
pub fn bootstrap_stream(seed: u64, index: u32) -> Stream {
    stream(seed, Purpose::Bootstrap, index)
}

/// A stream index named by `key` instead of by position: FNV-1a (32 bits)
/// of its UTF-8 bytes, so that a report's interval keeps its stream when
/// rows or groups are added before it.
pub fn keyed_index(key: &str) -> u32 {
    key.bytes().fold(0x811c_9dc5u32, |h, b| (h ^ b as u32).wrapping_mul(0x0100_0193))
}

/// The stream for `purpose` and `index` under `seed`.
pub fn stream(seed: u64, purpose: Purpose, index: u32) -> Stream {
    let mut key = [0u8; 32];
    key[..8].copy_from_slice(&seed.to_le_bytes());
    let mut rng = ChaCha8Rng::from_seed(key);
    rng.set_stream(((purpose as u64) << 32) | index as u64);
    rng
}

/// Uniform in `[0, 1)` with 53 random bits.
pub fn uniform01(rng: &mut Stream) -> f64 {
    (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// Uniform in `[lo, hi)`.
pub fn uniform(rng: &mut Stream, lo: f64, hi: f64) -> f64 {
    lo + (hi - lo) * uniform01(rng)
}

/// Uniform integer in `0..n` (Lemire's multiply-shift; bias below 2^-32 for
/// the sizes used here).
pub fn below(rng: &mut Stream, n: usize) -> usize {
    ((rng.next_u64() >> 32) * n as u64 >> 32) as usize
}

/// Standard normal by Box-Muller (one value per call; simple and fixed).
pub fn normal(rng: &mut Stream) -> f64 {
    let u1 = 1.0 - uniform01(rng); // (0, 1]: ln is finite
    let u2 = uniform01(rng);
    (-2.0 * crate::math::ln(u1)).sqrt() * crate::math::cos(crate::math::TAU * u2)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// First draws of four streams, computed outside this crate by a
    /// from-scratch ChaCha (8 rounds; key = seed little-endian then zeros,
    /// 64-bit block counter from 0, 64-bit nonce = `(purpose << 32) | index`;
    /// a u64 is two consecutive output words, low first).
    const GOLDEN: [u64; 4] = [18208016912531402678, 10169714446836754090, 6237164604156789343, 18029817026178674221];

    #[test]
    fn streams_differ_by_purpose_and_index_and_repeat_by_seed() {
        let a = stream(7, Purpose::Env, 0).next_u64();
        assert_eq!(a, stream(7, Purpose::Env, 0).next_u64());
        assert_ne!(a, stream(7, Purpose::Env, 1).next_u64());
        assert_ne!(a, stream(7, Purpose::Eval, 0).next_u64());
        assert_ne!(a, stream(8, Purpose::Env, 0).next_u64());
    }

    /// The documented key/stream layout against an independent ChaCha8: the
    /// derivation (or the ChaCha8 implementation under it) cannot change
    /// without changing these numbers, and with them every result.
    #[test]
    fn known_first_draws_pin_the_derivation() {
        let first = |seed, purpose, index| stream(seed, purpose, index).next_u64();
        assert_eq!(first(0, Purpose::Env, 0), GOLDEN[0]);
        assert_eq!(first(1, Purpose::LearnerInit, 3), GOLDEN[1]);
        assert_eq!(first(u64::MAX, Purpose::Baseline, u32::MAX), GOLDEN[2]);
        let mut s = stream(7, Purpose::Eval, 2);
        s.next_u64();
        assert_eq!(s.next_u64(), GOLDEN[3], "the second draw");
    }

    /// Every bit of the seed and of the index reaches the stream, and the
    /// index never spills into the purpose: the last index of one purpose
    /// and the first of the next are different streams.
    #[test]
    fn seed_bits_and_index_bits_all_matter_and_purposes_never_overlap() {
        let first = |seed, purpose, index| stream(seed, purpose, index).next_u64();
        let a = first(0, Purpose::Env, 0);
        for bit in [0, 31, 32, 63] {
            assert_ne!(first(1u64 << bit, Purpose::Env, 0), a, "seed bit {bit}");
        }
        for bit in [0, 16, 31] {
            assert_ne!(first(0, Purpose::Env, 1u32 << bit), a, "index bit {bit}");
        }
        let purposes = [Purpose::Env, Purpose::LearnerInit, Purpose::LearnerNoise, Purpose::LearnerSampling, Purpose::Eval, Purpose::Baseline, Purpose::Bootstrap, Purpose::LearnerSmoothing];
        for w in purposes.windows(2) {
            assert_ne!(first(3, w[0], u32::MAX), first(3, w[1], 0), "{:?} / {:?}", w[0], w[1]);
        }
        let mut all: Vec<u64> = purposes.iter().flat_map(|&p| (0..4).map(move |i| first(3, p, i))).collect();
        all.sort_unstable();
        all.dedup();
        assert_eq!(all.len(), purposes.len() * 4, "32 streams, 32 different first draws");
    }

    /// A run's streams derived together are the ones each consumer would
    /// derive alone: bundling them moves no draw of any run.
    #[test]
    fn a_runs_streams_are_each_consumers_own() {
        let first = |r: &Stream| r.clone().next_u64();
        let run = training_streams(9, 4);
        assert_eq!(run.learners.len(), 4);
        assert_eq!(first(&run.env), first(&stream(9, Purpose::Env, 0)));
        for (i, l) in run.learners.iter().enumerate() {
            let i = i as u32;
            assert_eq!(first(&l.init), first(&stream(9, Purpose::LearnerInit, i)), "init {i}");
            assert_eq!(first(&l.noise), first(&stream(9, Purpose::LearnerNoise, i)), "noise {i}");
            assert_eq!(first(&l.sampling), first(&stream(9, Purpose::LearnerSampling, i)), "sampling {i}");
            assert_eq!(first(&l.smoothing), first(&stream(9, Purpose::LearnerSmoothing, i)), "smoothing {i}");
        }
    }

    #[test]
    fn normal_has_unit_moments() {
        let mut r = stream(1, Purpose::Env, 0);
        let n = 200_000;
        let (mut s, mut s2) = (0.0, 0.0);
        for _ in 0..n {
            let x = normal(&mut r);
            s += x;
            s2 += x * x;
        }
        let mean = s / n as f64;
        let var = s2 / n as f64 - mean * mean;
        assert!(mean.abs() < 0.01, "mean {mean}");
        assert!((var - 1.0).abs() < 0.02, "var {var}");
    }

    #[test]
    fn below_stays_in_range() {
        let mut r = stream(3, Purpose::Env, 0);
        for n in [1usize, 2, 7, 100_000] {
            for _ in 0..1000 {
                assert!(below(&mut r, n) < n);
            }
        }
    }
}
