//! Agent-level tests: thread-count independence, save/load, warm-up, NaN.

use super::*;

/// One update of every agent on `threads` threads, through a pool made
/// for this call (training keeps one [`UpdatePool`] for the whole run).
fn update_all(agents: &mut [DdpgAgent], threads: usize) -> Result<(), LearnerError> {
    UpdatePool::new(threads).update_all(agents, 0)
}

/// An independent learner (the centralised ones are in `maddpg` below).
fn dims() -> AgentDims {
    AgentDims::independent(5, 2)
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
        let (o, ac, no, rw) = (u(5), u(2), u(5), u(1));
        a.remember(&Transition {
            obs: &o,
            action: &ac,
            others_action: &[],
            reward: rw[0],
            next_obs: &no,
            others_next_obs: &[],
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
            others_action: &[],
            reward: f32::NAN,
            next_obs: &z,
            others_next_obs: &[],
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
        pool.update_all(&mut plain, 0).unwrap();
        pool.update_all(&mut boxed, 0).unwrap();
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
    pool.update_all(std::slice::from_mut(&mut restored), 0).unwrap();
    pool.update_all(&mut boxed[2..3], 0).unwrap();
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
        pool.update_all(&mut b, 0).unwrap();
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
    let msg = pool.update_all(&mut agents, 0).unwrap_err().to_string();
    assert!(msg.contains("learner 3"), "{msg}");
    for a in &agents[..3] {
        assert_eq!(a.updates(), 1);
    }
    // The pool stays usable after an error.
    let mut fresh: Vec<DdpgAgent> = (0..4).map(|i| filled(5, i, 40)).collect();
    pool.update_all(&mut fresh, 0).unwrap();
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
    let dims = AgentDims::independent(1, 1);
    let run = |terminated: bool, truncated: bool| {
        let mut a = agent(dims, &c, 0, 0);
        for _ in 0..4 {
            a.remember(&Transition {
                obs: &[0.5],
                action: &[0.1],
                others_action: &[],
                reward: 1.0,
                next_obs: &[0.7],
                others_next_obs: &[],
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
        let before = a.diagnostics(50, &PeerTargets::NONE).unwrap();
        for _ in 0..1500 {
            a.update().unwrap();
        }
        (before, a.diagnostics(50, &PeerTargets::NONE).unwrap())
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
            let d = b.diagnostics(256, &PeerTargets::NONE).unwrap();
            assert_eq!(d.rows, 50, "at most the buffer's transitions");
            assert!(d.critic_loss.is_finite() && d.actor_norm > 0.0);
        }
    }
    assert_eq!(a.params_checksum(), b.params_checksum());
    let empty = agent(dims(), &cfg(), 5, 1);
    assert!(empty.diagnostics(256, &PeerTargets::NONE).is_none(), "nothing stored, nothing probed");
}

/// Centralised critics (`critic_input: AllActions`, MADDPG): the peers'
/// next actions of the TD target come from their target actors on the
/// next observations stored in the sampled rows.
mod maddpg {
    use super::*;
    use crate::nn::Mlp;

    /// A member of a team of `team` learners: obs 3, action 2, and each of
    /// the `team - 1` peers' action (2) and observation (3).
    fn team_dims(team: usize) -> AgentDims {
        AgentDims { obs_dim: 3, act_dim: 2, others_act_dim: 2 * (team - 1), others_obs_dim: 3 * (team - 1) }
    }

    /// Learner `idx` of a team of `team`, `n` random transitions stored
    /// (the peers' actions and next observations random too).
    fn member(seed: u64, idx: u32, team: usize, n: usize) -> DdpgAgent {
        let d = team_dims(team);
        let mut a = agent(d, &cfg(), seed, idx);
        let mut r = crate::rng::stream(seed, crate::rng::Purpose::Env, idx);
        let mut u = |k: usize| (0..k).map(|_| crate::rng::uniform(&mut r, -1.0, 1.0) as f32).collect::<Vec<_>>();
        for i in 0..n {
            let (o, ac, ot, no, on, rw) = (u(3), u(2), u(d.others_act_dim), u(3), u(d.others_obs_dim), u(1));
            a.remember(&Transition { obs: &o, action: &ac, others_action: &ot, reward: rw[0], next_obs: &no, others_next_obs: &on, terminated: i % 7 == 0, truncated: false });
        }
        a
    }

    /// A plain forward pass written out: `y_j = b_j + sum_k x_k W_kj` (k
    /// ascending), ReLU on hidden layers, the output activation last.
    fn by_hand(net: &Mlp, x: &[f32]) -> Vec<f32> {
        let mut v = x.to_vec();
        for l in 0..net.n_layers() {
            let d = net.layer(l);
            let mut y: Vec<f32> = d.b.to_vec();
            for (j, yj) in y.iter_mut().enumerate() {
                for (k, &xk) in v.iter().enumerate() {
                    *yj += xk * d.w[k * d.n_out + j];
                }
            }
            if l + 1 < net.n_layers() {
                for yj in &mut y {
                    *yj = if !(*yj <= 0.0) { *yj } else { 0.0 };
                }
            } else {
                net.out_act().apply(&mut y);
            }
            v = y;
        }
        v
    }

    /// Learner 0's TD targets, recomputed by hand from the sampled rows:
    /// `y = r + gamma Q'_0(o'_0, [mu'_0(o'_0), mu'_1(o'_1)])` with `o'_1`
    /// learner 1's next observation *stored in learner 0's row* and `mu'_1`
    /// learner 1's *target* actor (set apart from its online actor here).
    #[test]
    fn the_td_target_uses_the_peers_target_actors_on_the_stored_next_observations() {
        let mut a0 = member(11, 0, 2, 40);
        let mut a1 = member(11, 1, 2, 40);
        // Learner 1's target actor: another learner's network, so target
        // and online actor differ everywhere.
        a1.actor_target = agent(team_dims(2), &cfg(), 99, 1).actor.clone();
        assert_ne!(a1.actor_target().params(), a1.actor().params());
        let peers = [a0.actor_target().clone(), a1.actor_target().clone()];
        let mut p = a0.clone();
        a0.update_with(&PeerTargets::new(&peers)).unwrap().expect("past warm-up");
        p.gather_minibatch();
        let b = cfg().batch_size;
        let gamma = cfg().gamma;
        let mut hand = Vec::with_capacity(b);
        for r in 0..b {
            let next = &p.s.next_critic_in[r * 7..r * 7 + 3];
            let peer_obs = &p.s.others_next_obs[r * 3..(r + 1) * 3];
            let own = by_hand(&p.actor_target, next);
            // tanh outputs lie in [-1, 1]: the peer's clip is the identity.
            let peer = by_hand(&a1.actor_target, peer_obs);
            let q = by_hand(&p.critic_target, &[next, &own, &peer].concat())[0];
            hand.push(ddpg::td_target(p.s.reward[r], p.s.terminated[r], gamma, q));
        }
        let got = &a0.s.y[..b];
        assert_eq!(got.iter().map(|v| v.to_bits()).collect::<Vec<_>>(), hand.iter().map(|v| v.to_bits()).collect::<Vec<_>>(), "the TD targets to the bit: {got:?} vs {hand:?}");
        // The stored rows are what the gather read: each sampled slot's
        // peer observation block.
        for r in 0..b {
            let i = p.s.idx[r];
            assert_eq!(&p.s.others_next_obs[r * 3..(r + 1) * 3], p.buffer().get(i).others_next_obs);
        }
        // The peer's online actor would give other targets: the test can
        // tell the two apart.
        let online = [a0.actor_target().clone(), a1.actor().clone()];
        let mut r = p.clone();
        r.update_with(&PeerTargets::new(&online)).unwrap();
        assert_ne!(&r.s.y[..b], got);
    }

    /// The pool reads every peer's target actor as it stood before the
    /// step's updates: the same bytes as updating each learner in turn
    /// against a copy of the targets taken first, on any thread count; and
    /// reading the live targets (learner 0 already updated when learner 1
    /// reads it) would give other bytes.
    #[test]
    fn the_pool_reads_the_targets_of_before_the_step_on_any_thread_count() {
        let team = 3;
        let mk = || (0..team as u32).map(|i| member(21, i, team, 40)).collect::<Vec<_>>();
        let (mut by_hand, mut live) = (mk(), mk());
        let mut runs: Vec<Vec<DdpgAgent>> = (0..3).map(|_| mk()).collect();
        let mut pools: Vec<UpdatePool> = (1..=3).map(UpdatePool::new).collect();
        for _ in 0..12 {
            let before: Vec<Mlp> = by_hand.iter().map(|a| a.actor_target().clone()).collect();
            for a in &mut by_hand {
                a.update_with(&PeerTargets::new(&before)).unwrap();
            }
            for i in 0..team {
                let now: Vec<Mlp> = live.iter().map(|a| a.actor_target().clone()).collect();
                live[i].update_with(&PeerTargets::new(&now)).unwrap();
            }
            for (agents, pool) in runs.iter_mut().zip(&mut pools) {
                pool.update_all(agents, team).unwrap();
            }
        }
        for (t, agents) in runs.iter().enumerate() {
            for i in 0..team {
                assert_eq!(agents[i].to_bytes(), by_hand[i].to_bytes(), "{} threads, learner {i}", t + 1);
            }
        }
        assert_ne!(live[2].to_bytes(), by_hand[2].to_bytes(), "learner 2 would read targets moved this step");
    }

    /// A centralised learner without its peers is a wiring error, named.
    #[test]
    #[should_panic(expected = "its peers' target actors take 0 observation and give 0 action values, its replay rows hold 3 and its critic takes 2")]
    fn a_centralised_learner_without_peers_is_refused() {
        let mut a = member(5, 0, 2, 40);
        let _ = a.update();
    }

    /// The diagnostics' TD error uses the peers' target actors as an
    /// update does, and probing changes nothing.
    #[test]
    fn diagnostics_read_the_peers_and_change_nothing() {
        let (mut a, mut b) = (member(8, 1, 2, 40), member(8, 0, 2, 40));
        b.actor_target = agent(team_dims(2), &cfg(), 98, 0).actor.clone();
        for _ in 0..5 {
            let peers = [b.actor_target().clone(), a.actor_target().clone()];
            a.update_with(&PeerTargets::new(&peers)).unwrap();
        }
        let before = a.params_checksum();
        let peers = [b.actor_target().clone(), a.actor_target().clone()];
        let d = a.diagnostics(256, &PeerTargets::new(&peers)).unwrap();
        let other = [b.actor().clone(), a.actor_target().clone()];
        let e = a.diagnostics(256, &PeerTargets::new(&other)).unwrap();
        assert!(d.critic_loss.is_finite() && d.critic_loss != e.critic_loss, "{d:?} {e:?}");
        assert_eq!(a.params_checksum(), before);
    }
}
