//! Agent-level tests: thread-count independence, save/load, warm-up, NaN.

use super::*;

/// One update of every agent on `threads` threads, through a pool made
/// for this call (training keeps one [`UpdatePool`] for the whole run).
fn update_all(agents: &mut [DdpgAgent], threads: usize) -> Result<(), LearnerError> {
    UpdatePool::new(threads).update_all(agents)
}

fn dims() -> AgentDims {
    AgentDims { obs_dim: 5, act_dim: 2, others_act_dim: 4 }
}

/// A small learner: the spec's defaults with hidden [16, 16], batch 8, a
/// 50-transition buffer and warm-up 20.
fn cfg() -> DdpgConfig {
    small(vec![16, 16], 8, 50, Some(20))
}

fn small(hidden: Vec<usize>, batch_size: usize, buffer_capacity: usize, warmup: Option<usize>) -> DdpgConfig {
    let l = crate::spec::LearnerSpec { hidden, batch_size, buffer_capacity, warmup, ..Default::default() };
    DdpgConfig::from_learner_spec(&l, 0.1)
}

fn agent(dims: AgentDims, c: &DdpgConfig, seed: u64, idx: u32) -> DdpgAgent {
    DdpgAgent::new(dims, c, crate::rng::learner_streams(seed, idx), idx)
}

fn filled(seed: u64, idx: u32, n: usize) -> DdpgAgent {
    let mut a = agent(dims(), &cfg(), seed, idx);
    let mut r = crate::rng::stream(seed, crate::rng::Purpose::Env, idx);
    let mut u = |k: usize| (0..k).map(|_| crate::rng::uniform(&mut r, -1.0, 1.0) as f32).collect::<Vec<_>>();
    for i in 0..n {
        let (o, ac, ot, no, nt, rw) = (u(5), u(2), u(4), u(5), u(4), u(1));
        a.remember(&Transition {
            obs: &o,
            action: &ac,
            others_action: &ot,
            reward: rw[0],
            next_obs: &no,
            next_others_action: &nt,
            terminated: i % 7 == 0,
            truncated: i % 11 == 0,
        });
    }
    a
}

/// Fills the whole buffer with transitions whose reward is NaN.
fn fill_with_nan_rewards(a: &mut DdpgAgent) {
    let z = [0.0f32; 5];
    for _ in 0..50 {
        a.remember(&Transition {
            obs: &z,
            action: &[0.0, 0.0],
            others_action: &[0.0; 4],
            reward: f32::NAN,
            next_obs: &z,
            next_others_action: &[0.0; 4],
            terminated: false,
            truncated: false,
        });
    }
}

#[test]
fn warmup_defers_updates() {
    let mut a = filled(1, 0, 19);
    assert!(a.update().unwrap().is_none());
    let mut a = filled(1, 0, 20);
    let s = a.update().unwrap().unwrap();
    assert!(s.critic_loss.is_finite());
    assert_eq!(small(vec![8], 64, 100_000, None).warmup_len(), 100_000, "no warm-up given: wait for a full buffer");
    assert_eq!(small(vec![8], 64, 100_000, Some(10)).warmup_len(), 64, "never fewer than one minibatch");
}

#[test]
fn one_and_two_threads_give_identical_params() {
    let mk = || (0..5).map(|i| filled(3, i, 40)).collect::<Vec<_>>();
    let (mut a, mut b, mut c) = (mk(), mk(), mk());
    for _ in 0..30 {
        update_all(&mut a, 1).unwrap();
        update_all(&mut b, 2).unwrap();
        update_all(&mut c, 3).unwrap();
    }
    for i in 0..5 {
        assert_eq!(a[i].params_checksum(), b[i].params_checksum());
        assert_eq!(a[i].params_checksum(), c[i].params_checksum());
        assert_eq!(a[i].actor().params(), b[i].actor().params());
        assert_eq!(a[i].updates(), 30);
    }
    // learners differ from each other
    assert_ne!(a[0].params_checksum(), a[1].params_checksum());
}

/// The pool runs learners behind the `Learner` trait (as an experiment
/// holds them, boxed) to the same bytes as the concrete agents, and a
/// checkpointed state written through the trait restores them exactly.
#[test]
fn boxed_learners_update_and_checkpoint_as_the_concrete_agents() {
    let mut plain: Vec<DdpgAgent> = (0..4).map(|i| filled(5, i, 40)).collect();
    let mut boxed: Vec<Box<dyn Learner>> = (0..4).map(|i| Box::new(filled(5, i, 40)) as Box<dyn Learner>).collect();
    let mut pool = UpdatePool::new(2);
    for _ in 0..10 {
        pool.update_all(&mut plain).unwrap();
        pool.update_all(&mut boxed).unwrap();
    }
    for (p, b) in plain.iter().zip(&boxed) {
        assert_eq!(p.to_bytes(), b.to_bytes(), "learner {}", b.index());
        assert_eq!(b.updates(), 10);
    }
    let mut w = crate::codec::Writer::default();
    boxed[2].write_state(&mut w);
    let bytes = w.bytes;
    // As a resumed run does: a fresh learner of the same seed, then the state.
    let mut restored: Box<dyn Learner> = Box::new(agent(dims(), &cfg(), 5, 2));
    restored.read_state(&mut crate::codec::Reader::new(&bytes)).unwrap();
    assert_eq!(restored.to_bytes(), boxed[2].to_bytes());
    pool.update_all(std::slice::from_mut(&mut restored)).unwrap();
    pool.update_all(&mut boxed[2..3]).unwrap();
    assert_eq!(restored.to_bytes(), boxed[2].to_bytes(), "the restored learner continues as the original");
}

/// One long-lived pool, as training uses it: workers must be woken from
/// both states, spinning (back-to-back steps) and parked (a pause longer
/// than their spin), and the result must not depend on either.
#[test]
fn persistent_pool_matches_one_thread_across_parked_and_spinning_workers() {
    let mk = || (0..5).map(|i| filled(4, i, 40)).collect::<Vec<_>>();
    let (mut a, mut b) = (mk(), mk());
    let mut pool = UpdatePool::new(3);
    for step in 0..30 {
        update_all(&mut a, 1).unwrap();
        if step % 10 == 9 {
            std::thread::sleep(std::time::Duration::from_millis(3));
        }
        pool.update_all(&mut b).unwrap();
    }
    for i in 0..5 {
        assert_eq!(a[i].params_checksum(), b[i].params_checksum(), "learner {i}");
        assert_eq!(b[i].updates(), 30);
    }
}

/// An error in a worker's chunk comes back to the caller, and every other
/// agent is still updated.
#[test]
fn pool_returns_a_workers_error_and_updates_the_rest() {
    let mut agents: Vec<DdpgAgent> = (0..4).map(|i| filled(5, i, 40)).collect();
    fill_with_nan_rewards(&mut agents[3]);
    let mut pool = UpdatePool::new(2);
    let msg = pool.update_all(&mut agents).unwrap_err().to_string();
    assert!(msg.contains("learner 3"), "{msg}");
    for a in &agents[..3] {
        assert_eq!(a.updates(), 1);
    }
    // The pool stays usable after an error.
    let mut fresh: Vec<DdpgAgent> = (0..4).map(|i| filled(5, i, 40)).collect();
    pool.update_all(&mut fresh).unwrap();
}

#[test]
fn training_changes_targets_and_is_seed_reproducible() {
    let mut a = filled(4, 0, 40);
    let mut b = filled(4, 0, 40);
    let before = a.params_checksum();
    for _ in 0..10 {
        a.update().unwrap();
        b.update().unwrap();
    }
    assert_ne!(before, a.params_checksum());
    assert_eq!(a.params_checksum(), b.params_checksum());
    assert_ne!(a.actor().params(), a.actor_target().params());
}

#[test]
fn save_load_round_trips_exactly() {
    let mut a = filled(5, 2, 40);
    for _ in 0..5 {
        a.update().unwrap();
    }
    let dir = std::env::temp_dir().join(format!("encircle_ddpg_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("agent2.bin");
    a.save(&p).unwrap();
    let mut fresh = agent(dims(), &cfg(), 99, 2);
    assert_ne!(fresh.params_checksum(), a.params_checksum());
    fresh.load(&p).unwrap();
    assert_eq!(fresh.params_checksum(), a.params_checksum());
    assert_eq!(fresh.to_bytes(), a.to_bytes());
    // wrong shape is rejected
    let mut other = agent(AgentDims { obs_dim: 6, ..dims() }, &cfg(), 0, 2);
    assert!(other.load(&p).is_err());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn non_finite_reward_is_reported_with_learner_and_quantity() {
    let mut a = filled(6, 3, 20);
    fill_with_nan_rewards(&mut a);
    let e = a.update().unwrap_err();
    let msg = e.to_string();
    assert!(msg.contains("learner 3") && msg.contains("TD target"), "{msg}");
}

#[test]
fn terminated_masks_bootstrap_but_truncated_does_not() {
    // The same transition four times: the TD target is r when terminated,
    // and r + gamma Q'(s', mu'(s')) (computed here from the target networks)
    // otherwise, truncated or not.
    let c = small(vec![8], 4, 4, Some(4));
    let dims = AgentDims { obs_dim: 1, act_dim: 1, others_act_dim: 0 };
    let run = |terminated: bool, truncated: bool| {
        let mut a = agent(dims, &c, 0, 0);
        for _ in 0..4 {
            a.remember(&Transition {
                obs: &[0.5],
                action: &[0.1],
                others_action: &[],
                reward: 1.0,
                next_obs: &[0.7],
                next_others_action: &[],
                terminated,
                truncated,
            });
        }
        let mut cache = crate::nn::MlpCache::new(a.actor_target(), 1);
        let mu = a.actor_target().forward(&[0.7], 1, &mut cache)[0];
        let mut cache = crate::nn::MlpCache::new(a.critic_target(), 1);
        let q = a.critic_target().forward(&[0.7, mu], 1, &mut cache)[0];
        (a.update().unwrap().unwrap().mean_target, 1.0 + c.gamma as f64 * q as f64)
    };
    assert_eq!(run(true, false).0, 1.0);
    for truncated in [false, true] {
        let (y, expect) = run(false, truncated);
        assert!((y - expect).abs() < 1e-6, "truncated {truncated}: y {y}, r + gamma Q' {expect}");
        assert!((y - 1.0).abs() > 1e-4, "the bootstrap term is not negligible in this test");
    }
}

#[test]
fn config_carries_every_value_of_the_spec_learner_section() {
    use crate::spec::{LearnerSpec, NoiseSpec};
    let l = LearnerSpec {
        hidden: vec![7, 9],
        actor_lr: 2e-3,
        critic_lr: 3e-3,
        gamma: 0.95,
        tau: 0.02,
        batch_size: 16,
        buffer_capacity: 123,
        warmup: Some(77),
        noise: NoiseSpec::OrnsteinUhlenbeck { theta: 0.15, sigma_start: 0.4, sigma_end: 0.1, decay_steps: 9 },
        ..Default::default()
    };
    let c = DdpgConfig::from_learner_spec(&l, 0.05);
    assert_eq!((c.hidden.as_slice(), c.batch_size, c.buffer_capacity, c.warmup), (&[7, 9][..], 16, 123, Some(77)));
    assert_eq!((c.actor_lr, c.critic_lr, c.gamma, c.tau), (2e-3, 3e-3, 0.95, 0.02));
    assert_eq!(c.noise, NoiseConfig { process: NoiseProcess::OrnsteinUhlenbeck { theta: 0.15, dt: 0.05 }, sigma_start: 0.4, sigma_end: 0.1, decay_steps: 9, bound: crate::spec::NoiseBound::Clip });
    // The one source of defaults: the spec's (sigma 0.5 decaying to 0.05).
    let d = DdpgConfig::from_learner_spec(&LearnerSpec::default(), 0.1);
    assert_eq!((d.noise.sigma_start, d.noise.sigma_end, d.noise.decay_steps), (0.5, 0.05, 1_200_000));
}

#[test]
fn inverting_gradients_slow_toward_a_bound_and_push_back_beyond_it() {
    // d < 0 raises a: factor (1 - a) / 2; d > 0 lowers it: (a + 1) / 2.
    let mut d = [-1.0f32, -1.0, 1.0, 1.0, -1.0, 1.0];
    let a = [0.0f32, 0.9, 0.9, -0.9, 1.5, -1.5];
    ddpg::invert_gradients(&mut d, &a);
    assert_eq!(d, [-0.5, -0.050000012, 0.95, 0.050000012, 0.25, -0.25]);
    // Beyond +1 a step up turns into a step down (d > 0); below -1 a step
    // down turns into a step up (d < 0): both point back into the box.
}

/// A learner of `cfg()` with `edit` applied, whose actor's output bias is
/// set to +12 on both components: every output saturated (tanh(12) is 1
/// in f32, so 1 - y^2 is exactly 0), as a collapsed actor is.
fn saturated(edit: impl Fn(&mut crate::spec::LearnerSpec)) -> DdpgAgent {
    let mut l = crate::spec::LearnerSpec { hidden: vec![16, 16], batch_size: 8, buffer_capacity: 50, warmup: Some(20), ..Default::default() };
    edit(&mut l);
    let c = DdpgConfig::from_learner_spec(&l, 0.1);
    let mut a = agent(dims(), &c, 3, 0);
    a.set_actor_output_bias(&[12.0, 12.0]);
    let donor = filled(3, 0, 50);
    for i in 0..50 {
        a.remember(&donor.buffer().get(i));
    }
    a
}

#[test]
fn a_saturated_tanh_actor_stays_saturated_and_the_remedies_bring_it_back() {
    let run = |mut a: DdpgAgent| {
        let before = a.diagnostics(50).unwrap();
        for _ in 0..1500 {
            a.update().unwrap();
        }
        (before, a.diagnostics(50).unwrap())
    };
    // The printed learner: no gradient reaches the actor, ever.
    let (before, after) = run(saturated(|_| {}));
    assert_eq!(before.saturated_share, 1.0);
    assert_eq!(after.saturated_share, 1.0, "a saturated tanh actor gets no gradient");
    assert!(after.mean_action.iter().all(|m| (m - 1.0).abs() < 1e-12), "it stays at the corner of the action box: {:?}", after.mean_action);
    // The pre-activation penalty and the inverted gradients pull it back.
    for (name, edit) in [
        ("preact_l2", Box::new(|l: &mut crate::spec::LearnerSpec| l.actor_preact_l2 = 0.01) as Box<dyn Fn(&mut crate::spec::LearnerSpec)>),
        ("inverting gradients", Box::new(|l: &mut crate::spec::LearnerSpec| l.actor_output = crate::spec::ActorOutput::LinearInvertingGradients)),
    ] {
        let (before, after) = run(saturated(edit));
        assert_eq!(before.saturated_share, 1.0, "{name}");
        assert!(after.saturated_share < 0.5 && after.mean_abs_preact < before.mean_abs_preact / 4.0, "{name}: {before:?} -> {after:?}");
    }
}

#[test]
fn a_linear_actor_acts_inside_the_box() {
    let l = crate::spec::LearnerSpec { hidden: vec![16, 16], batch_size: 8, buffer_capacity: 50, warmup: Some(20), actor_output: crate::spec::ActorOutput::LinearInvertingGradients, ..Default::default() };
    let mut a = agent(dims(), &DdpgConfig::from_learner_spec(&l, 0.1), 3, 0);
    a.set_actor_output_bias(&[5.0, -5.0]);
    let mut out = [0.0f32; 2];
    let mut cache = a.act_scratch();
    a.act(&[0.1; 5], &mut out, &mut cache);
    assert_eq!(out, [1.0, -1.0]);
    for _ in 0..100 {
        a.act_noisy(&[0.1; 5], &mut out);
        assert!(out.iter().all(|v| v.abs() <= 1.0), "{out:?}");
    }
}

#[test]
fn probing_diagnostics_never_changes_training() {
    let (mut a, mut b) = (filled(5, 1, 50), filled(5, 1, 50));
    for k in 0..60 {
        a.update().unwrap();
        b.update().unwrap();
        if k % 7 == 0 {
            let d = b.diagnostics(256).unwrap();
            assert_eq!(d.rows, 50, "at most the buffer's transitions");
            assert!(d.critic_loss.is_finite() && d.actor_norm > 0.0);
        }
    }
    assert_eq!(a.params_checksum(), b.params_checksum());
    let empty = agent(dims(), &cfg(), 5, 1);
    assert!(empty.diagnostics(256).is_none(), "nothing stored, nothing probed");
}
