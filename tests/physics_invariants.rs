//! Physics invariants over many seeded random steps, including bodies driven
//! at full acceleration straight into each other and into obstacles.

use encircle::math::{from_angle, Pos2, Vec2};
use encircle::rng::{stream, uniform, Purpose};
use encircle::sim::World;
use encircle::spec::{parse_str, Spec, TargetMotion};

fn spec(file: &str) -> Spec {
    let text = std::fs::read_to_string(format!("{}/reproductions/{file}", env!("CARGO_MANIFEST_DIR"))).unwrap();
    parse_str(&text, file).unwrap()
}

fn assert_invariants(w: &World, label: &str) {
    let s = &w.state;
    let half = w.spec().arena_size / 2.0;
    let eps = 1e-9;
    for (i, b) in s.robots.iter().chain(std::iter::once(&s.target)).enumerate() {
        let is_target = i == s.robots.len();
        let lim = if is_target { &w.spec().target } else { &w.spec().robot };
        if b.mass.is_finite() {
            assert!(b.vel.norm() <= lim.max_speed + eps, "{label}: body {i} speed {} > {}", b.vel.norm(), lim.max_speed);
        }
        assert!(b.pos.x.abs() <= half - b.radius + eps && b.pos.y.abs() <= half - b.radius + eps, "{label}: body {i} left the arena at {:?}", b.pos);
        for o in &s.obstacles {
            let d = (b.pos - o.pos).norm();
            assert!(d >= b.radius + o.radius - eps, "{label}: body {i} inside an obstacle: distance {d} < {}", b.radius + o.radius);
        }
    }
}

#[test]
fn random_full_thrust_keeps_speed_arena_and_obstacle_invariants() {
    for file in ["sim1_priority.ron", "sim2_moving.ron", "sim3_escaping.ron"] {
        let sp = spec(file);
        for seed in 0..10u64 {
            let mut w = World::new(&sp.world, &sp.target_motion, stream(seed, Purpose::Env, 0));
            let mut cmd = stream(seed, Purpose::Eval, 99);
            for ep in 0..3 {
                w.reset().unwrap();
                for step in 0..200 {
                    // Full-magnitude accelerations in random directions, often well beyond a_max.
                    let accels: Vec<Vec2> = (0..sp.world.robots)
                        .map(|_| from_angle(uniform(&mut cmd, 0.0, 6.3)) * uniform(&mut cmd, 0.0, 5.0))
                        .collect();
                    let ta = from_angle(uniform(&mut cmd, 0.0, 6.3)) * 5.0;
                    w.step(&accels, ta);
                    assert_invariants(&w, &format!("{file} seed {seed} episode {ep} step {step}"));
                }
            }
        }
    }
}

#[test]
fn head_on_at_max_speed_does_not_pass_through_an_obstacle_or_each_other() {
    let mut sp = spec("sim2_moving.ron");
    sp.world.robots = 2;
    sp.target_motion = TargetMotion::Stationary;
    let mut w = World::new(&sp.world, &sp.target_motion, stream(0, Purpose::Env, 0));
    w.reset().unwrap();
    let v = sp.world.robot.max_speed;
    // Robot 0 races at an obstacle on the left, robot 1 at robot 0 from the right.
    w.state.target.pos = Pos2::new(0.0, 0.8);
    w.state.obstacles = vec![encircle::sim::Obstacle { pos: Pos2::new(-0.5, 0.0), radius: 0.05, safe_radius: 0.1 }];
    w.state.robots[0].pos = Pos2::new(-0.2, 0.0);
    w.state.robots[0].vel = Vec2::new(-v, 0.0);
    w.state.robots[1].pos = Pos2::new(0.3, 0.0);
    w.state.robots[1].vel = Vec2::new(-v, 0.0);
    for _ in 0..40 {
        w.step(&[Vec2::new(-10.0, 0.0), Vec2::new(-10.0, 0.0)], Vec2::zeros());
        let s = &w.state;
        assert!(s.robots[0].pos.x > -0.5, "robot 0 crossed the obstacle centre: {:?}", s.robots[0].pos);
        assert!(s.robots[1].pos.x > s.robots[0].pos.x, "robot 1 passed through robot 0");
        assert!((s.robots[0].pos - s.obstacles[0].pos).norm() >= 0.1 - 1e-9);
        // Pinned between an obstacle and a pushing robot, the iterative solver
        // may leave a sub-millimetre robot-robot overlap; never a pass-through.
        assert!((s.robots[1].pos - s.robots[0].pos).norm() >= 0.1 - 1e-3, "overlap {}", 0.1 - (s.robots[1].pos - s.robots[0].pos).norm());
    }
    // Two robots head-on at max speed: they stop at contact, never swap sides.
    w.state.obstacles.clear();
    w.state.robots[0].pos = Pos2::new(-0.3, 0.0);
    w.state.robots[0].vel = Vec2::new(v, 0.0);
    w.state.robots[1].pos = Pos2::new(0.3, 0.0);
    w.state.robots[1].vel = Vec2::new(-v, 0.0);
    for _ in 0..30 {
        w.step(&[Vec2::new(10.0, 0.0), Vec2::new(-10.0, 0.0)], Vec2::zeros());
        assert!(w.state.robots[0].pos.x < w.state.robots[1].pos.x, "robots passed through each other");
    }
}

/// The acceleration a step applies is read back from the state it leaves
/// (v1 = v0 + (a - (c/m) v0) dt, p1 = p0 + v1 dt, the model of Section 5),
/// not from `integrate`'s return value: it agrees with the return value, is
/// the command itself below a_max, and above a_max has exactly the norm
/// a_max and the command's direction. Speeds never exceed v_max and, once
/// the clamp acts, sit exactly on it.
#[test]
fn applied_acceleration_read_from_the_state_reaches_but_never_exceeds_a_max() {
    let sp = spec("sim2_moving.ron");
    let p = &sp.world.robot;
    let (dt, k) = (0.1, p.damping / p.mass);
    let mut r = stream(5, Purpose::Eval, 0);
    let (mut below, mut above, mut speed_clamped) = (0, 0, 0);
    for n in 0..10_000 {
        // Every other start is near v_max, where the speed clamp can act.
        let lo = if n % 2 == 0 { 0.0 } else { 0.95 * p.max_speed };
        let v0 = from_angle(uniform(&mut r, 0.0, 6.3)) * uniform(&mut r, lo, p.max_speed);
        let p0 = Pos2::new(uniform(&mut r, -1.0, 1.0), uniform(&mut r, -1.0, 1.0));
        let cmd = from_angle(uniform(&mut r, 0.0, 6.3)) * uniform(&mut r, 0.0, 2.0 * p.max_accel);
        let mut b = encircle::sim::Body { pos: p0, vel: v0, radius: 0.05, safe_radius: 0.1, mass: p.mass };
        let a = encircle::sim::integrate(&mut b, cmd, p, dt);
        let speed = b.vel.norm();
        assert!(speed <= p.max_speed * (1.0 + 1e-12), "speed {speed} > v_max {}", p.max_speed);
        assert!((b.pos - p0 - b.vel * dt).norm() < 1e-12, "p1 = p0 + v1 dt");
        if speed >= p.max_speed * (1.0 - 1e-12) {
            // The speed clamp acted: the step's velocity change tells nothing
            // about a, but the speed sits exactly on the limit.
            speed_clamped += 1;
            continue;
        }
        let applied = (b.vel - v0) / dt + v0 * k;
        assert!((applied - a).norm() < 1e-9, "state says {applied:?}, integrate says {a:?}");
        assert!(applied.norm() <= p.max_accel + 1e-9, "|a| {} > a_max {}", applied.norm(), p.max_accel);
        if cmd.norm() <= p.max_accel {
            below += 1;
            assert!((applied - cmd).norm() < 1e-9, "below a_max the command is applied as is: {applied:?} vs {cmd:?}");
        } else {
            above += 1;
            assert!((applied.norm() - p.max_accel).abs() < 1e-9, "above a_max the bound is reached: |a| = {}", applied.norm());
            assert!(applied.perp(&cmd).abs() < 1e-9 * cmd.norm() && applied.dot(&cmd) > 0.0, "the clamp keeps the direction");
        }
    }
    assert!(below > 1000 && above > 1000 && speed_clamped > 100, "every branch exercised: {below} {above} {speed_clamped}");
}

/// Limit cases of the damped point mass under constant full thrust from
/// rest: without a speed limit the velocity converges to the terminal speed
/// a_max m / c of dv/dt = a - (c/m) v, monotonically; with v_max below that
/// (Table 1's robots: 0.3 / 0.1 = 3 m/s > 0.8 m/s) it rises monotonically to
/// exactly v_max and stays there.
#[test]
fn full_thrust_reaches_the_terminal_speed_or_exactly_v_max() {
    let sp = spec("sim2_moving.ron");
    let p = sp.world.robot.clone();
    let terminal = p.max_accel * p.mass / p.damping;
    assert!(terminal > p.max_speed, "test setup: the speed limit binds");
    let dir = from_angle(0.7);
    for (limit, want) in [(1e6, terminal), (p.max_speed, p.max_speed)] {
        let params = encircle::spec::BodySpec { max_speed: limit, ..p.clone() };
        let mut b = encircle::sim::Body { pos: Pos2::origin(), vel: Vec2::zeros(), radius: 0.05, safe_radius: 0.1, mass: p.mass };
        let mut last = 0.0;
        for _ in 0..6000 {
            encircle::sim::integrate(&mut b, dir * 10.0, &params, 0.1);
            let s = b.vel.norm();
            assert!(s >= last - 1e-12 && s <= want * (1.0 + 1e-12), "speed {s} after {last}, limit {want}");
            assert!(b.vel.perp(&dir).abs() < 1e-9, "thrust keeps the direction");
            last = s;
        }
        assert!((last - want).abs() < 1e-9, "v_max {limit}: final speed {last}, expected {want}");
    }
}
