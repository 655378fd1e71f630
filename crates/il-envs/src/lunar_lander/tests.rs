//! Tests of the LunarLander port: terrain, bodies, engines, rewards, settings and determinism.

use super::physics::engine_powers;
use super::*;

fn run(env: &mut LunarLander, seed: u64, actions: impl IntoIterator<Item = Action>) -> Vec<Step> {
    env.reset(seed).unwrap();
    let mut out = vec![];
    for a in actions {
        let step = env.step(&a).unwrap();
        let done = step.done();
        out.push(step);
        if done {
            break;
        }
    }
    out
}

#[test]
fn the_terrain_wraps_around_and_flattens_the_pad() {
    let mut height = [0.0; CHUNKS + 1];
    for (i, h) in height.iter_mut().enumerate() {
        *h = 0.1 * i as f64;
    }
    let t = Terrain::from_heights(height);
    // Index -1 is the last raw height, as in Python.
    assert!((t.smooth_y[0] - 0.33 * (1.1 + 0.0 + 0.1)).abs() < 1e-12);
    for i in 4..=6 {
        assert!(
            (t.smooth_y[i] - 0.99 * HELIPAD_Y).abs() < 1e-12,
            "chunk {i}: {}",
            t.smooth_y[i]
        );
    }
    assert_eq!(t.chunk_x[4], HELIPAD_X1);
    assert_eq!(t.chunk_x[6], HELIPAD_X2);
    assert_eq!(t.chunk_x[CHUNKS - 1], W);
}

#[test]
fn the_bodies_have_the_originals_mass() {
    let mut env = LunarLander::discrete();
    env.reset(0).unwrap();
    let w = env.world.as_ref().unwrap();
    let lander = &w.sim.bodies[physics::LANDER];
    assert!((lander.mass - 4.8167).abs() < 1e-3, "lander mass {}", lander.mass);
    // The centre of mass sits 0.1013 m above the original's body origin.
    assert!((lander.local_center.y - 0.1013).abs() < 1e-3 && lander.local_center.x.abs() < 1e-6);
    let leg = &w.sim.bodies[physics::LEGS[0]];
    assert!((leg.mass - 0.0711).abs() < 1e-3, "leg mass {}", leg.mass);
}

#[test]
fn a_lander_left_alone_falls_and_crashes() {
    for seed in 0..5 {
        let mut env = LunarLander::discrete();
        let steps = run(&mut env, seed, std::iter::repeat_n(Action::Discrete(0), MAX_STEPS));
        let last = steps.last().unwrap();
        assert!(last.terminated && !last.truncated, "seed {seed}");
        assert_eq!(last.reward, -100.0);
        assert_eq!(last.success, Some(false));
        assert!(steps.len() < 200, "seed {seed}: fell for {} steps", steps.len());
        let state = env.lander_state().unwrap();
        assert!(state.game_over || state.position[0] <= 0.0 || state.position[0] >= W as f32);
        // It fell: far below its start, and faster and faster until the ground.
        assert!(state.position[1] < 6.0, "seed {seed}: y {}", state.position[1]);
        let vy: Vec<f32> = steps[..20].iter().map(|s| s.obs.to_vec()[3]).collect();
        assert!(vy.windows(2).all(|w| w[1] < w[0]), "seed {seed}: {vy:?}");
    }
}

#[test]
fn the_main_engine_pushes_along_the_bodys_up_axis() {
    let tilt = || std::iter::repeat_n(Action::Discrete(1), 25);
    let mut checked = 0;
    for seed in 0..10 {
        let mut env = LunarLander::discrete();
        let a = run(&mut env, seed, tilt().chain([Action::Discrete(2)]));
        let va = env.lander_state().unwrap();
        let b = run(&mut env, seed, tilt().chain([Action::Discrete(0)]));
        let vb = env.lander_state().unwrap();
        if a.len() < 26 || b.len() < 26 || a[24].obs.to_vec()[6] + a[24].obs.to_vec()[7] > 0.0 {
            continue;
        }
        let angle = vb.angle;
        assert!(
            angle.abs() > 0.1,
            "seed {seed}: the side engine did not tilt the lander ({angle})"
        );
        let dv = [va.velocity[0] - vb.velocity[0], va.velocity[1] - vb.velocity[1]];
        let up = [-angle.sin(), angle.cos()];
        let along = dv[0] * up[0] + dv[1] * up[1];
        let across = dv[0] * up[1] - dv[1] * up[0];
        // 13 * (4/30 + 2 d0) with |d0| <= 1/30, over the lander and its legs (4.96 kg).
        assert!(along > 0.15 && along < 0.6, "seed {seed}: along {along}");
        // The dispersion tilts the jet by at most atan((1/30) / (2/30)).
        assert!(
            across.abs() <= 0.5 * along + 1e-3,
            "seed {seed}: across {across} along {along}"
        );
        checked += 1;
    }
    assert!(checked >= 5, "only {checked} seeds checked");
}

#[test]
fn rewards_are_the_shaping_differences_minus_fuel() {
    let obs_shaping = |o: &Observation| {
        let v: Vec<f64> = o.to_vec().into_iter().map(f64::from).collect();
        shaping(&v.try_into().unwrap())
    };
    let mut rng = SeededRng::seed_from_u64(9);
    for (seed, continuous) in [(1, false), (2, false), (3, true)] {
        let mut env = if continuous {
            LunarLander::continuous()
        } else {
            LunarLander::discrete()
        };
        let mut prev = obs_shaping(&env.reset(seed).unwrap().obs);
        for _ in 0..MAX_STEPS {
            let a = if continuous {
                Action::Continuous(vec![rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0)])
            } else {
                Action::Discrete(rng.random_range(0..4))
            };
            let (m, s, _) = engine_powers(&a);
            let step = env.step(&a).unwrap();
            let parts = env.last_reward_parts().unwrap();
            assert_eq!(parts.m_power, m);
            assert_eq!(parts.s_power, s);
            if step.terminated {
                assert!(step.reward == -100.0 || step.reward == 100.0, "{}", step.reward);
                break;
            }
            let now = obs_shaping(&step.obs);
            let want = now - prev - 0.3 * m - 0.03 * s;
            assert!((step.reward - want).abs() < 2e-3, "reward {} vs {want}", step.reward);
            assert!((parts.shaping - now).abs() < 2e-3 && (parts.prev_shaping - prev).abs() < 2e-3);
            prev = now;
            if step.truncated {
                break;
            }
        }
    }
}

#[test]
fn the_continuous_throttle_maps_like_the_original() {
    assert_eq!(engine_powers(&Action::Continuous(vec![0.0, 0.0])), (0.0, 0.0, 0.0));
    assert_eq!(engine_powers(&Action::Continuous(vec![0.5, 0.5])), (0.75, 0.0, 0.0));
    assert_eq!(engine_powers(&Action::Continuous(vec![1.0, -0.75])), (1.0, 0.75, -1.0));
    assert_eq!(engine_powers(&Action::Continuous(vec![-1.0, 1.0])), (0.0, 1.0, 1.0));
    assert_eq!(engine_powers(&Action::Discrete(1)), (0.0, 1.0, -1.0));
    assert_eq!(engine_powers(&Action::Discrete(3)), (0.0, 1.0, 1.0));
}

#[test]
fn bad_settings_and_actions_are_errors() {
    let err = LunarLander::with_settings(
        false,
        SolverSettings {
            velocity_iterations: 0,
            ..SolverSettings::default()
        },
    )
    .unwrap_err()
    .to_string();
    assert!(err.contains("`velocity_iterations` = 0"), "{err}");
    let bad = SolverSettings {
        velocity_tolerance: f32::NAN,
        ..SolverSettings::default()
    };
    assert!(
        LunarLander::with_settings(true, bad)
            .unwrap_err()
            .to_string()
            .contains("`velocity_tolerance` = NaN")
    );
    let mut env = LunarLander::discrete();
    assert!(matches!(env.step(&Action::Discrete(0)), Err(EnvError::NotRunning)));
    env.reset(0).unwrap();
    assert!(env.step(&Action::Discrete(4)).unwrap_err().to_string().contains("0..4"));
    assert!(env.step(&Action::Continuous(vec![0.0, 0.0])).is_err());
}

/// FNV-1a over the bits of every observation and reward.
fn trajectory_hash(continuous: bool) -> u64 {
    let mut hash = 0xcbf2_9ce4_8422_2325u64;
    let mut eat = |bits: u64| {
        for b in bits.to_le_bytes() {
            hash = (hash ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3);
        }
    };
    let mut env = if continuous {
        LunarLander::continuous()
    } else {
        LunarLander::discrete()
    };
    for seed in 0..3u64 {
        for v in env.reset(seed).unwrap().obs.to_vec() {
            eat(u64::from(v.to_bits()));
        }
        for t in 0..MAX_STEPS as u64 {
            let k = (t * 7 + seed) % 4;
            let a = if continuous {
                Action::Continuous(vec![k as f32 / 3.0, 1.0 - 2.0 * ((t / 5) % 2) as f32])
            } else {
                Action::Discrete(k as usize)
            };
            let step = env.step(&a).unwrap();
            for v in step.obs.to_vec() {
                eat(u64::from(v.to_bits()));
            }
            eat(step.reward.to_bits());
            if step.done() {
                break;
            }
        }
    }
    hash
}

#[test]
fn the_same_seed_gives_a_bit_identical_trajectory() {
    const GOLDEN: [u64; 2] = [0xdf48_546d_3919_8fee, 0xe2c3_a421_0155_f8a2];
    let got = [trajectory_hash(false), trajectory_hash(true)];
    assert_eq!(got, [trajectory_hash(false), trajectory_hash(true)], "two runs differ");
    assert_eq!(
        got, GOLDEN,
        "the LunarLander trajectories changed (new hashes {got:#x?}); if the change is intended, \
         set GOLDEN in crates/il-envs/src/lunar_lander/tests.rs to the new hashes"
    );
}

/// Gymnasium 1.4's draws for `reset(seed=0)`: 12 heights, the push, the reset step's two
/// dispersions (printed by recording `np_random.uniform` as `bench/fidelity` does).
const GYMNASIUM_SEED_0_DRAWS: [f64; 16] = [
    4.246411248809696,
    1.7985780917591354,
    0.27315682624129795,
    0.11018423685686063,
    5.421801594668483,
    6.085037181851479,
    4.044238505114532,
    4.8633104065599895,
    3.624166609769486,
    6.233816158585122,
    5.439023694143548,
    0.0182566678009873,
    714.8085531751387,
    -932.8288493890713,
    0.45931089285988813,
    -0.648688758794882,
];

#[test]
fn from_gymnasiums_draws_the_first_observation_and_the_free_fall_are_gymnasiums() {
    let mut draws = GYMNASIUM_SEED_0_DRAWS.to_vec();
    draws.extend([0.0; 40]);
    let mut env = LunarLander::discrete();
    let first = env.reset_replaying(draws).unwrap().obs.to_vec();
    // Gymnasium's `reset(seed=0)` observation.
    let gymnasium = [
        0.005_706_119,
        1.399_033_7,
        0.577_965_3,
        -0.528_299_7,
        -0.006_605_304,
        -0.130_917_65,
    ];
    for (k, (ours, theirs)) in first.iter().zip(gymnasium).enumerate() {
        assert!(
            (ours - theirs).abs() < 2e-4,
            "value {k}: ours {ours}, Gymnasium {theirs}"
        );
    }
    let mut obs = first;
    for _ in 0..20 {
        obs = env.step(&Action::Discrete(0)).unwrap().obs.to_vec();
    }
    // Gymnasium after 20 no-op steps. The velocities agree closely; the positions drift by
    // rapier's substepping of gravity (0.0015 m a step, 3/8 g dt^2 against Box2D's one Euler step).
    let gymnasium = [
        0.119_876_38,
        1.035_865_5,
        0.577_535_75,
        -1.060_742_3,
        -0.135_745_69,
        -0.128_964_1,
    ];
    let tolerance = [2e-3, 6e-3, 2e-3, 2e-3, 2e-3, 2e-3];
    for k in 0..6 {
        assert!(
            (obs[k] - gymnasium[k]).abs() < tolerance[k],
            "value {k} after 20 steps: ours {}, Gymnasium {}",
            obs[k],
            gymnasium[k]
        );
    }
}

#[test]
fn a_spinning_lander_keeps_its_legs_on_their_joints_and_its_centre_of_mass_on_a_line() {
    let mut env = LunarLander::discrete();
    env.reset(0).unwrap();
    let iterations = env.settings().iterations();
    let w = env.world.as_mut().unwrap();
    w.sim.gravity = solver::Vec2::ZERO;
    let centre = |w: &World| {
        let (mut mass, mut com, mut p) = (0.0, solver::Vec2::ZERO, solver::Vec2::ZERO);
        for b in &w.sim.bodies {
            mass += b.mass;
            com += b.mass * b.c;
            p += b.mass * b.v;
        }
        (com * (1.0 / mass), p * (1.0 / mass))
    };
    let dt = (1.0 / FPS) as f32;
    // Spin it up with pure angular impulses, then let it turn freely for two seconds. The
    // joints' impulses and position corrections are internal: the centre of mass keeps its
    // line; the position solver keeps each leg's anchor on the lander's within Box2D's slop.
    for _ in 0..5 {
        let lander = &mut w.sim.bodies[physics::LANDER];
        lander.w += lander.inv_i * 1.0;
        w.sim.collide();
        w.sim.solve(dt, iterations);
    }
    let (com0, v0) = centre(w);
    let turned0 = w.sim.bodies[physics::LANDER].a;
    for n in 1..=100 {
        w.sim.collide();
        w.sim.solve(dt, iterations);
        let (com, _) = centre(w);
        let drift = (com - (com0 + v0 * (n as f32 * dt))).length();
        assert!(drift < 1e-3, "step {n}: the centre of mass left its line by {drift} m");
        for j in &w.sim.joints {
            let a = w.sim.bodies[j.body_a].transform().apply(j.local_anchor_a);
            let b = w.sim.bodies[j.body_b].transform().apply(j.local_anchor_b);
            let gap = (a - b).length();
            assert!(gap <= solver::LINEAR_SLOP, "step {n}: a joint opened by {gap} m");
        }
    }
    let turns = (w.sim.bodies[physics::LANDER].a - turned0) / (2.0 * std::f32::consts::PI);
    assert!(turns > 1.0, "it spun: {turns} turns in two seconds");
}

#[test]
fn replayed_draws_are_checked_and_must_last() {
    let mut env = LunarLander::discrete();
    let err = env.reset_replaying(vec![1.0; 15]).unwrap_err().to_string();
    assert!(err.contains("at least 16 draws") && err.contains("got 15"), "{err}");
    let mut bad = GYMNASIUM_SEED_0_DRAWS.to_vec();
    bad[12] = 1500.0;
    let err = env.reset_replaying(bad).unwrap_err().to_string();
    assert!(
        err.contains("draw 12 (initial force component) = 1500 is outside [-1000, 1000]"),
        "{err}"
    );
    let mut bad = GYMNASIUM_SEED_0_DRAWS.to_vec();
    bad[3] = f64::NAN;
    let err = env.reset_replaying(bad).unwrap_err().to_string();
    assert!(err.contains("draw 3 (terrain height) = NaN"), "{err}");
    // Two steps' worth of dispersions, then an error naming the step.
    let mut draws = GYMNASIUM_SEED_0_DRAWS.to_vec();
    draws.extend([0.5; 4]);
    env.reset_replaying(draws).unwrap();
    env.step(&Action::Discrete(2)).unwrap();
    env.step(&Action::Discrete(2)).unwrap();
    let err = env.step(&Action::Discrete(2)).unwrap_err().to_string();
    assert!(
        err.contains("step 2 needs 2 more dispersion draws and 0 are left of 20"),
        "{err}"
    );
    // A seeded reset leaves the replay behind.
    env.reset(0).unwrap();
    for _ in 0..10 {
        env.step(&Action::Discrete(2)).unwrap();
    }
}

/// A world of one box over a flat edge from x = -5 to 5, for the solver's own tests.
fn box_over_flat_ground(y: f32, vy: f32, half_height: f32) -> solver::World {
    let mut b = solver::Body::new(
        solver::Polygon::boxed(0.5, half_height),
        1.0,
        0.2,
        solver::Vec2::new(0.0, y),
        0.0,
    );
    b.v = solver::Vec2::new(0.0, vy);
    let ground = solver::Edge {
        v1: solver::Vec2::new(-5.0, 0.0),
        v2: solver::Vec2::new(5.0, 0.0),
        friction: 0.2,
    };
    solver::World::new(solver::Vec2::new(0.0, -10.0), vec![b], vec![ground], vec![])
}

#[test]
fn a_dropped_box_rests_one_slop_into_the_skins_and_sleeps_after_half_a_second_of_rest() {
    let mut w = box_over_flat_ground(0.6, 0.0, 0.25);
    let iterations = SolverSettings::default().iterations();
    let dt = (1.0 / FPS) as f32;
    let (mut touched, mut asleep_at) = (None, None);
    for step in 0..200 {
        w.collide();
        if touched.is_none() && w.touching(0, 0) {
            touched = Some(step);
        }
        if w.solve(dt, iterations) {
            asleep_at = Some(step);
            break;
        }
    }
    let (touched, asleep_at) = (touched.expect("it landed"), asleep_at.expect("it fell asleep"));
    // Box2D's contacts rest where the skins (1 cm each) overlap by the linear slop: the cores
    // 2 cm - 5 mm apart.
    let gap = w.bodies[0].c.y - 0.25;
    assert!((gap - 0.015).abs() < 5e-4, "cores {gap} m apart");
    assert!(w.bodies[0].v.length() < 0.01);
    // Asleep once still for 0.5 s (25 steps, the touching one first), and not much later.
    assert!(
        (touched + 24..touched + 60).contains(&asleep_at),
        "touched at {touched}, asleep at {asleep_at}"
    );
}

#[test]
fn a_thin_box_falling_faster_than_its_thickness_per_step_is_stopped_by_the_time_of_impact() {
    // 5 cm thick, falling 0.6 m per step: a discrete step alone would carry it through the edge.
    let mut w = box_over_flat_ground(0.5, -30.0, 0.025);
    let iterations = SolverSettings::default().iterations();
    w.collide();
    w.solve((1.0 / FPS) as f32, iterations);
    let b = &w.bodies[0];
    assert!(
        b.c.y > 0.025,
        "the box went through the ground: its centre is at {}",
        b.c.y
    );
    assert!(b.v.y.abs() < 1.0, "its fall was stopped: vy {}", b.v.y);
    // The contact began inside the step, and the listener heard of it there.
    assert_eq!(w.toi_events, [(0, 0, true)]);
    // Without the time-of-impact pass the same step ends below the ground.
    let mut w = box_over_flat_ground(0.5, -30.0, 0.025);
    w.collide();
    let plain = 0.5 + (1.0 / FPS) as f32 * (-30.0 - 10.0 * (1.0 / FPS) as f32);
    assert!(plain < -0.025, "the test's fall is fast enough: {plain}");
}

#[test]
fn in_flight_the_legs_stand_where_gymnasiums_do() {
    // Gymnasium 1.4 (seed 459, steps 50 to 150 of its heuristic, bench/fidelity): the legs at
    // 0.345-0.346 and -0.349 rad from the lander: their limits (0.4 and -0.4) are of the joint
    // angle, which pybox2d measures from the legs' angles at creation (0.05 i).
    let mut env = LunarLander::discrete();
    env.reset(3).unwrap();
    for _ in 0..40 {
        env.step(&Action::Discrete(0)).unwrap();
    }
    let s = env.lander_state().unwrap();
    assert!(
        !s.leg_contact[0] && !s.leg_contact[1] && !s.game_over,
        "still in the air"
    );
    let rel = [s.leg_angles[0] - s.angle, s.leg_angles[1] - s.angle];
    assert!(
        (rel[0] - 0.3455).abs() < 0.003,
        "leg 0 at {} rad from the lander",
        rel[0]
    );
    assert!(
        (rel[1] + 0.349).abs() < 0.003,
        "leg 1 at {} rad from the lander",
        rel[1]
    );
}
