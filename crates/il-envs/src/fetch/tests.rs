//! Behaviour tests of the Fetch tasks: response, physics sanity, rewards, sampling, determinism.

use il_core::rand::{RngExt, SeedableRng};

use super::constants::{HEIGHT_OFFSET, OBJ_MIN_DISTANCE, OBJ_RANGE, TARGET_AIR_MAX, TARGET_RANGE};
use super::*;

fn act(a: [f32; 4]) -> Action {
    Action::Continuous(a.to_vec())
}

fn step(env: &mut FetchEnv, a: [f32; 4]) -> Step {
    env.step(&act(a)).unwrap()
}

/// Proportional moves towards `target` with the fingers at `grip`, for `steps` steps.
fn drive(env: &mut FetchEnv, target: [f64; 3], grip: f32, steps: usize) {
    for _ in 0..steps {
        let g = env.grip_pos();
        let a = [0, 1, 2].map(|k| ((target[k] - g[k]) * 12.0).clamp(-1.0, 1.0) as f32);
        step(env, [a[0], a[1], a[2], grip]);
    }
}

#[test]
fn a_full_action_moves_the_gripper_about_0_032_m_per_step_and_it_stops_within_a_step() {
    for axis in [0, 2] {
        let mut env = FetchEnv::reach();
        env.reset(0).unwrap();
        let mut a = [0.0; 4];
        a[axis] = 1.0;
        let mut last = env.grip_pos()[axis];
        for s in 0..5 {
            step(&mut env, a);
            let moved = env.grip_pos()[axis] - last;
            last = env.grip_pos()[axis];
            assert!((0.029..0.034).contains(&moved), "axis {axis} step {s}: moved {moved}");
        }
        step(&mut env, [0.0; 4]);
        let overshoot = env.grip_pos()[axis] - last;
        assert!(
            overshoot.abs() < 0.0025,
            "axis {axis}: went on {overshoot} m after a = 0"
        );
        last = env.grip_pos()[axis];
        step(&mut env, [0.0; 4]);
        let after = env.grip_pos()[axis] - last;
        assert!(after.abs() < 0.0005, "axis {axis}: still moving {after} m per step");
    }
}

#[test]
fn smaller_actions_move_proportionally_less() {
    for (a, lo, hi) in [(0.5, 0.014, 0.018), (0.2, 0.0055, 0.0075), (-1.0, -0.034, -0.029)] {
        let mut env = FetchEnv::reach();
        env.reset(1).unwrap();
        step(&mut env, [0.0, a, 0.0, 0.0]);
        let y0 = env.grip_pos()[1];
        step(&mut env, [0.0, a, 0.0, 0.0]);
        let moved = env.grip_pos()[1] - y0;
        assert!((lo..hi).contains(&moved), "a = {a}: moved {moved}");
    }
}

#[test]
fn zero_action_sags_a_few_millimetres_over_an_episode() {
    let mut env = FetchEnv::reach();
    env.reset(2).unwrap();
    let start = env.grip_pos();
    for _ in 0..MAX_STEPS {
        step(&mut env, [0.0; 4]);
    }
    let end = env.grip_pos();
    let drift = [0, 1, 2].map(|k| end[k] - start[k]);
    assert!((-0.010..-0.004).contains(&drift[2]), "z drift {drift:?}");
    assert!(drift[0].abs() < 0.002 && drift[1].abs() < 1e-9, "xy drift {drift:?}");
}

/// Grip-site heights after each of `steps` repeats of `a` from the Push start (fingertips
/// pressed into the table by the original's setup), with the x travel of each step.
fn on_the_table(a: [f32; 4], steps: usize) -> Vec<(f64, f64)> {
    let mut env = FetchEnv::push();
    env.reset(0).unwrap();
    (0..steps)
        .map(|_| {
            let x = env.grip_pos()[0];
            step(&mut env, a);
            (env.grip_pos()[2], env.grip_pos()[0] - x)
        })
        .collect()
}

#[test]
fn the_fingertips_rest_on_the_table_and_press_into_it_as_in_the_original() {
    // The original (bench/fidelity/fetch_probes.py): from the Push start at z = 0.4136 the grip
    // site rises to 0.4195 within 3 to 4 steps of a = 0, and settles at 0.4153 when pressed down.
    let rest = on_the_table([0.0; 4], 8);
    assert!(rest[0].0 > 0.415, "no rise in the first step: {rest:?}");
    assert!(rest[3..].iter().all(|(z, _)| (z - 0.4195).abs() < 5e-4), "{rest:?}");
    let pressed = on_the_table([0.0, 0.0, -1.0, 0.0], 8);
    assert!(
        pressed[2..].iter().all(|(z, _)| (z - 0.4153).abs() < 5e-4),
        "{pressed:?}"
    );
    // Off the Push start too: Reach's gripper driven down stops on the table the same way.
    let mut env = FetchEnv::reach();
    env.reset(3).unwrap();
    for _ in 0..10 {
        step(&mut env, [0.0, 0.0, -1.0, 0.0]);
    }
    let z = env.grip_pos()[2];
    assert!((z - 0.4153).abs() < 5e-4, "grip z {z}");
}

#[test]
fn the_table_brakes_a_gripper_sliding_on_it_as_the_originals_fingertips_do() {
    // The original's travel per step, from the Push start: 0.031-0.033 m sliding without
    // pressing, 0.012 pressing down fully, 0.020-0.023 pressing with -0.3. Our fitted contact
    // gives 0.032, 0.0106 and 0.025 (bench/fidelity/table_fit.py); the bounds take both.
    for (a, lo, hi) in [(0.0, 0.029, 0.034), (-1.0, 0.0095, 0.0135), (-0.3, 0.019, 0.027)] {
        let travel = on_the_table([1.0, 0.0, a, 0.0], 6);
        assert!(
            travel[2..].iter().all(|(_, dx)| (lo..hi).contains(dx)),
            "dz = {a}: {travel:?}"
        );
    }
}

#[test]
fn blocked_fingers_read_closed_but_give_when_the_gripper_accelerates() {
    // The original's blocked gripper has damped finger joints without actuators, and resets
    // their positions to 0 after every step, not their velocities: a full move shows observed finger
    // velocities (times dt) of 2e-4 to 2e-3 (bench/fidelity/fetch_probes.py).
    let mut env = FetchEnv::reach();
    env.reset(0).unwrap();
    let mut largest: f64 = 0.0;
    for a in [1.0, 1.0, 1.0, 1.0, -1.0, -1.0] {
        step(&mut env, [0.0, a, 0.0, 0.0]);
        let obs = env.observation();
        // Closed to the f32 rounding of rapier's positions.
        assert!(
            obs[3..5].iter().all(|q| q.abs() < 1e-6),
            "finger positions {:?}",
            &obs[3..5]
        );
        largest = largest.max(obs[8].abs()).max(obs[9].abs());
    }
    assert!((2e-4..3e-3).contains(&largest), "largest finger velocity {largest}");
}

#[test]
fn the_palm_collides_with_the_block() {
    // A block between wide-open fingers, 1 cm into the gripper link's box: pushed out.
    let block_xy = [1.3, 0.75];
    let palm_bottom = constants::PALM_CENTRE[2] - constants::PALM_HALF[2];
    let top = constants::TABLE_TOP + 2.0 * constants::BLOCK_HALF;
    let grip = [block_xy[0], block_xy[1], top - palm_bottom - 0.01];
    let mut scene = Scene::new(grip, Some(block_xy), true);
    scene.set_finger_targets([0.05; 2]);
    for _ in 0..200 {
        scene.substep(grip, grip);
    }
    let z = scene.block().unwrap().pos[2];
    assert!(z < BLOCK_REST_Z - 0.005, "the block stayed at {z} under the palm");
}

#[test]
fn the_block_rests_on_the_table() {
    for task in [FetchTask::Push, FetchTask::PickAndPlace] {
        let mut env = FetchEnv::new(task);
        env.reset(4).unwrap();
        let start = env.object_pos().unwrap();
        assert!((start[2] - BLOCK_REST_Z).abs() < 1e-6, "{start:?}");
        for _ in 0..MAX_STEPS {
            step(&mut env, [0.0; 4]);
        }
        let b = env.block_state().unwrap();
        let moved = [0, 1, 2].map(|k| b.pos[k] - start[k]);
        assert!(
            moved.iter().all(|m| m.abs() < 0.002),
            "{task:?}: the block moved {moved:?}"
        );
        let obs = env.observation();
        assert!(
            obs[11..14].iter().all(|r| r.abs() < 1e-3),
            "{task:?}: block turned {:?}",
            &obs[11..14]
        );
        assert!(
            obs[17..20].iter().all(|w| w.abs() < 1e-4),
            "{task:?}: block spins {:?}",
            &obs[17..20]
        );
    }
}

#[test]
fn a_push_moves_the_block() {
    let mut env = FetchEnv::push();
    env.reset(5).unwrap();
    let b = env.object_pos().unwrap();
    // Up, over to 6 cm on the -x side of the block, down onto the table, then 10 cm along +x.
    let g = env.grip_pos();
    drive(&mut env, [g[0], g[1], b[2] + 0.1], 0.0, 8);
    drive(&mut env, [b[0] - 0.06, b[1], b[2] + 0.1], 0.0, 20);
    drive(&mut env, [b[0] - 0.06, b[1], b[2] - 0.03], 0.0, 6);
    let before = env.object_pos().unwrap();
    assert!(
        (before[0] - b[0]).abs() < 1e-3,
        "touched the block too early: {b:?} {before:?} {env:?}"
    );
    drive(&mut env, [b[0] + 0.06, b[1], b[2] - 0.03], 0.0, 15);
    let after = env.object_pos().unwrap();
    assert!(after[0] - b[0] > 0.07, "pushed from {b:?} to {after:?}");
    assert!(
        (after[1] - b[1]).abs() < 0.02 && (after[2] - b[2]).abs() < 0.002,
        "{after:?}"
    );
}

#[test]
fn the_fingers_open_and_close_like_the_originals_servos() {
    let mut env = FetchEnv::pick_and_place();
    env.reset(6).unwrap();
    assert!(
        env.finger_qpos().iter().all(|q| q.abs() < 1e-6),
        "{:?}",
        env.finger_qpos()
    );
    let mut opening = vec![];
    for _ in 0..3 {
        step(&mut env, [0.0, 0.0, 0.0, 1.0]);
        opening.push(env.finger_qpos());
    }
    // Original: 0.0407, 0.0516, 0.0501.
    assert!((0.03..0.05).contains(&opening[0][0]), "{opening:?}");
    assert!(
        opening[1..]
            .iter()
            .all(|q| q.iter().all(|&qi| (0.045..0.052).contains(&qi))),
        "{opening:?}"
    );
    let mut closing = vec![];
    for _ in 0..4 {
        step(&mut env, [0.0, 0.0, 0.0, -1.0]);
        closing.push(env.finger_qpos());
    }
    // Original: 0.0399, 0.0183, -0.0013, 0.0003.
    assert!((0.03..0.046).contains(&closing[0][0]), "{closing:?}");
    assert!(
        closing[2..].iter().all(|q| q.iter().all(|&qi| qi.abs() < 0.004)),
        "{closing:?}"
    );
    let q = env.finger_qpos();
    assert!((q[0] - q[1]).abs() < 1e-4, "the fingers move symmetrically: {q:?}");
}

#[test]
fn a_closed_gripper_lifts_the_block_and_drops_it_when_opened() {
    let mut env = FetchEnv::pick_and_place();
    env.reset(7).unwrap();
    let b = env.object_pos().unwrap();
    drive(&mut env, [b[0], b[1], b[2] + 0.06], 1.0, 12);
    drive(&mut env, [b[0], b[1], b[2]], 1.0, 6);
    drive(&mut env, [b[0], b[1], b[2]], -1.0, 4);
    let q = env.finger_qpos();
    assert!(
        q.iter().all(|qi| (0.021..0.027).contains(qi)),
        "fingers should clamp the 5 cm block near 0.024: {q:?}"
    );
    drive(&mut env, [b[0], b[1], b[2] + 0.15], -1.0, 12);
    let lifted = env.object_pos().unwrap();
    assert!(
        lifted[2] - b[2] > 0.12,
        "block at {lifted:?}, gripper at {:?}",
        env.grip_pos()
    );
    let held = env.observation();
    assert!(
        held[6..9].iter().all(|r| r.abs() < 0.01),
        "the block slipped in the grasp: {:?}",
        &held[6..9]
    );
    for _ in 0..15 {
        step(&mut env, [0.0, 0.0, 0.0, 1.0]);
    }
    let dropped = env.object_pos().unwrap();
    assert!(
        (dropped[2] - BLOCK_REST_Z).abs() < 0.01,
        "block should be back on the table: {dropped:?}"
    );
}

#[test]
fn rewards_success_and_goals_agree() {
    for task in FetchTask::ALL {
        let mut env = FetchEnv::new(task);
        let mut rng = SeededRng::seed_from_u64(8);
        for seed in 0..3 {
            env.reset(seed).unwrap();
            let goal = env.desired_goal();
            for t in 0..MAX_STEPS {
                // Random moves, drawn towards the goal half the time so that some steps succeed.
                let g = env.achieved_goal();
                let mut a = [0; 4].map(|_| rng.random_range(-1.0..1.0f32));
                if t % 2 == 0 {
                    for k in 0..3 {
                        a[k] = ((goal[k] - g[k]) * 20.0).clamp(-1.0, 1.0) as f32;
                    }
                }
                let s = step(&mut env, a);
                let obs = s.obs.to_vec();
                assert_eq!(obs.len(), task.input_len());
                let n = task.observation_len();
                assert_eq!(&obs[n..], &goal.map(|x| x as f32), "the goal is the last 3 values");
                let at = if task.has_object() { 3 } else { 0 };
                assert_eq!(&obs[at..at + 3], &env.achieved_goal().map(|x| x as f32));
                let d = env.goal_distance();
                assert_eq!(s.success, Some(d < 0.05), "{task:?} t {t}: d {d}");
                assert_eq!(s.reward, if d > 0.05 { -1.0 } else { 0.0 });
                assert!(!s.terminated);
                assert_eq!(s.truncated, t + 1 == MAX_STEPS);
            }
            assert!(matches!(env.step(&act([0.0; 4])), Err(EnvError::NotRunning)));
        }
    }
    // The goal-seeking Reach episodes must have succeeded somewhere, or the test proves nothing.
    let mut env = FetchEnv::reach();
    env.reset(0).unwrap();
    let goal = env.desired_goal();
    drive(&mut env, goal, 0.0, 20);
    assert!(env.is_success(), "{env:?}");
}

#[test]
fn goals_and_blocks_are_sampled_in_the_original_ranges() {
    let mut in_air = 0;
    let n = 400;
    for seed in 0..n {
        for task in FetchTask::ALL {
            let init = task.initial_gripper_pos();
            let mut rng = SeededRng::seed_from_u64(seed);
            let e = goals::sample(&mut rng, init, task.has_object(), task.target_in_the_air());
            let goal_xy_in_range = e
                .goal
                .iter()
                .zip(&init)
                .take(2)
                .all(|(g, i)| (g - i).abs() <= TARGET_RANGE);
            assert!(goal_xy_in_range, "{task:?} {e:?}");
            match task {
                FetchTask::Reach => {
                    assert!(e.block_xy.is_none());
                    assert!((e.goal[2] - init[2]).abs() <= TARGET_RANGE);
                }
                FetchTask::Push => assert_eq!(e.goal[2], HEIGHT_OFFSET),
                FetchTask::PickAndPlace => {
                    assert!((HEIGHT_OFFSET..HEIGHT_OFFSET + TARGET_AIR_MAX).contains(&e.goal[2]));
                    in_air += usize::from(e.goal[2] > HEIGHT_OFFSET);
                }
            }
            if let Some(xy) = e.block_xy {
                let d = (xy[0] - init[0]).hypot(xy[1] - init[1]);
                assert!(
                    d >= OBJ_MIN_DISTANCE && (0..2).all(|k| (xy[k] - init[k]).abs() <= OBJ_RANGE),
                    "{xy:?}"
                );
            }
        }
    }
    let frac = in_air as f64 / n as f64;
    assert!(
        (0.42..0.58).contains(&frac),
        "{frac} of the PickAndPlace goals in the air"
    );
    // The env draws the same episode from the same seed.
    let mut env = FetchEnv::pick_and_place();
    env.reset(17).unwrap();
    let mut rng = SeededRng::seed_from_u64(17);
    let e = goals::sample(&mut rng, FetchTask::PickAndPlace.initial_gripper_pos(), true, true);
    assert_eq!(env.desired_goal(), e.goal);
    let b = env.object_pos().unwrap();
    assert!((b[0] - e.block_xy.unwrap()[0]).abs() < 1e-6);
}

#[test]
fn bad_actions_are_errors_that_name_the_value() {
    let mut env = FetchEnv::push();
    assert!(matches!(env.step(&act([0.0; 4])), Err(EnvError::NotRunning)));
    env.reset(0).unwrap();
    let err = env.step(&Action::Continuous(vec![0.0; 3])).unwrap_err().to_string();
    assert!(err.contains("3 values") && err.contains("needs 4"), "{err}");
    let err = env.step(&act([0.0, f32::NAN, 0.0, 0.0])).unwrap_err().to_string();
    assert!(err.contains("index 1") && err.contains("NaN"), "{err}");
    let err = env.step(&Action::Discrete(1)).unwrap_err().to_string();
    assert!(err.contains("discrete action 1"), "{err}");
}

#[test]
fn out_of_range_actions_are_clipped_as_in_the_original() {
    let mut a = FetchEnv::reach();
    let mut b = FetchEnv::reach();
    a.reset(9).unwrap();
    b.reset(9).unwrap();
    let sa = step(&mut a, [3.0, -2.0, 1.5, 7.0]);
    let sb = step(&mut b, [1.0, -1.0, 1.0, 1.0]);
    assert_eq!(sa.obs, sb.obs);
}

#[test]
fn the_optional_success_hold_ends_the_episode() {
    let mut env = FetchEnv::reach().with_success_hold(5);
    env.reset(0).unwrap();
    let mut held = 0;
    for t in 0..MAX_STEPS {
        let g = env.grip_pos();
        let goal = env.desired_goal();
        let a = [0, 1, 2].map(|k| ((goal[k] - g[k]) * 12.0).clamp(-1.0, 1.0) as f32);
        let s = step(&mut env, [a[0], a[1], a[2], 0.0]);
        held = if s.success == Some(true) { held + 1 } else { 0 };
        if s.terminated {
            assert_eq!(held, 5, "terminated at t {t}");
            return;
        }
    }
    panic!("the episode did not end early");
}

/// FNV-1a over 64-bit words.
fn fnv(words: impl IntoIterator<Item = u64>) -> u64 {
    let mut h: u64 = 0xcbf29ce484222325;
    for w in words {
        for b in w.to_le_bytes() {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x100000001b3);
        }
    }
    h
}

/// Hash of the state and observations after a 50-step run of seeded random actions.
fn run_hash(task: FetchTask, seed: u64) -> u64 {
    let mut env = FetchEnv::new(task);
    let mut rng = SeededRng::seed_from_u64(seed);
    let mut words: Vec<u64> = env
        .reset(seed)
        .unwrap()
        .obs
        .to_vec()
        .iter()
        .map(|x| u64::from(x.to_bits()))
        .collect();
    for _ in 0..MAX_STEPS {
        let a = [0; 4].map(|_| rng.random_range(-1.0..1.0f32));
        let s = step(&mut env, a);
        words.extend(s.obs.to_vec().iter().map(|x| u64::from(x.to_bits())));
    }
    words.extend(env.state_bits());
    fnv(words)
}

#[test]
fn reruns_are_bit_identical() {
    for task in FetchTask::ALL {
        assert_eq!(run_hash(task, 3), run_hash(task, 3), "{task:?}");
        assert_ne!(run_hash(task, 3), run_hash(task, 4), "{task:?}");
    }
}

#[test]
fn golden_hashes() {
    let golden = [
        (FetchTask::Reach, 0xf9f7_c16c_07ba_c739u64),
        (FetchTask::Push, 0x5981_7049_55b1_12e0),
        (FetchTask::PickAndPlace, 0x54e4_5e93_fc9b_8296),
    ];
    let got: Vec<(FetchTask, u64)> = golden.iter().map(|&(task, _)| (task, run_hash(task, 12345))).collect();
    assert!(
        golden.iter().zip(&got).all(|(want, got)| want.1 == got.1),
        "the 50-step runs of seed 12345 hash to {got:#018x?}, expected {golden:#018x?}. If the physics changed on \
         purpose, put the new values in `golden_hashes` (crates/il-envs/src/fetch/tests.rs) and say why in the \
         commit; if not, something broke determinism"
    );
}
