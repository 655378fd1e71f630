//! Tests of the Invaders rules, observations, frame skip and determinism.

use super::forecast::*;
use super::formation::*;
use super::game::*;
use super::*;

fn rng() -> SeededRng {
    SeededRng::seed_from_u64(3)
}

/// A fresh game whose mystery ship does not come for a long while.
fn quiet() -> InvadersState {
    InvadersState::new(100_000)
}

const STAY: Input = Input { dx: 0, fire: false };
const FIRE: Input = Input { dx: 0, fire: true };

/// Ticks until `done` holds (at most `max` frames), returning the points scored and the frames.
fn tick_until(s: &mut InvadersState, input: Input, max: u32, done: impl Fn(&InvadersState) -> bool) -> (u32, u32) {
    let mut rng = rng();
    let mut points = 0;
    for f in 1..=max {
        points += s.tick(input, &mut rng);
        if done(s) {
            return (points, f);
        }
    }
    panic!("condition not reached in {max} frames: {s:?}");
}

/// The input that walks the cannon towards column `col` and fires once the game's own shot
/// prediction says the shot would end at `target`.
fn aim(s: &InvadersState, col: usize, target: ShotEnd) -> Input {
    let centre = s.formation.col_x(col) + INVADER_W / 2 - CANNON_W / 2;
    let want = (CANNON_MIN..=CANNON_MAX)
        .filter(|&x| s.predict_shot(x + CANNON_W / 2, (x - s.cannon_x).unsigned_abs()).0 == target)
        .min_by_key(|&x| (x - s.cannon_x).abs())
        .unwrap_or(centre);
    let dx = (want - s.cannon_x).signum();
    let x = (s.cannon_x + dx).clamp(CANNON_MIN, CANNON_MAX);
    let fire = s.shot.is_none() && s.predict_shot(x + CANNON_W / 2, 0).0 == target;
    Input { dx, fire }
}

#[test]
fn a_shot_destroys_an_invader_and_scores_its_rows_points() {
    for (row, col) in [(5, 0), (5, 3), (0, 2)] {
        let mut s = quiet();
        // Clear the target's column below it, so the shot can reach it.
        for r in row + 1..ROWS {
            s.formation.alive[r][col] = false;
        }
        s.shields = [0; 3];
        let alive = s.formation.count();
        let mut r = rng();
        let mut points = 0;
        for _ in 0..3000 {
            points += s.tick(aim(&s, col, ShotEnd::Invader(row, col)), &mut r);
            if s.score > 0 {
                break;
            }
        }
        assert!(!s.formation.alive[row][col], "row {row} col {col} survived: {s:?}");
        assert_eq!(points, ROW_POINTS[row], "row {row}");
        assert_eq!(s.formation.count(), alive - 1);
    }
    assert_eq!(
        ROW_POINTS.iter().rev().copied().collect::<Vec<_>>(),
        [5, 10, 15, 20, 25, 30]
    );
}

#[test]
fn the_mystery_ship_is_worth_200() {
    let mut s = quiet();
    s.mystery = Some((-MYSTERY_W + 1, 1));
    s.shields = [0; 3];
    let mut r = rng();
    let mut points = 0;
    while s.mystery.is_some() {
        let fire = s.shot.is_none() && s.predict_shot(s.cannon_x + CANNON_W / 2, 0).0 == ShotEnd::Mystery;
        points += s.tick(Input { dx: 0, fire }, &mut r);
    }
    assert_eq!(points, MYSTERY_POINTS);
}

#[test]
fn shots_and_bombs_erode_shields_block_by_block() {
    let mut s = quiet();
    let full = s.shields[1].count_ones();
    // A bomb over the middle shield's left half falls onto it and erodes one block per hit.
    s.bombs[0] = Some((SHIELD_XS[1] + 2, SHIELD_Y - 30));
    let (_, _) = tick_until(&mut s, STAY, 100, |s| s.bombs[0].is_none());
    assert_eq!(s.shields[1].count_ones(), full - 1, "a bomb erodes one block");
    for _ in 0..3 {
        s.bombs[0] = Some((SHIELD_XS[1] + 2, SHIELD_Y - 30));
        tick_until(&mut s, STAY, 100, |s| s.bombs[0].is_none());
    }
    assert_eq!(s.shields[1].count_ones(), full - 4);
    // Enough bombs dig through: a later one passes the shield and reaches the ground.
    let mut through = false;
    for _ in 0..SHIELD_ROWS {
        s.bombs[0] = Some((SHIELD_XS[1] + 2, SHIELD_Y - 30));
        tick_until(&mut s, STAY, 100, |s| s.bombs[0].is_none());
        let col_clear = (0..SHIELD_ROWS).all(|r| !s.shield_at(SHIELD_XS[1] + 2, SHIELD_Y + 2 * r as i32));
        through |= col_clear;
    }
    assert!(through, "the column never cleared: {:#x}", s.shields[1]);
    // The player's shot erodes the shield from below.
    let before = s.shields[0].count_ones();
    s.cannon_x = SHIELD_XS[0] + 4;
    tick_until(&mut s, FIRE, 60, |s| s.shot.is_none());
    assert_eq!(s.shields[0].count_ones(), before - 1);
    assert_eq!(s.score, 0);
}

#[test]
fn a_bomb_on_the_cannon_costs_a_life_and_the_last_ends_the_game() {
    let mut s = quiet();
    for lives in (0..LIVES).rev() {
        s.bombs[0] = Some((s.cannon_x + 2, CANNON_Y - 20));
        s.bombs[1] = Some((10, 100));
        tick_until(&mut s, STAY, 100, |s| s.lives == lives);
        assert_eq!(s.lives, lives);
        assert!(s.bombs.iter().all(|b| b.is_none()), "the bombs are cleared after a hit");
        assert_eq!(s.game_over, lives == 0);
        if lives > 0 {
            assert_eq!(s.respawn, RESPAWN_FRAMES);
            // Away after the hit: the cannon is not hit again and ignores input.
            let x = s.cannon_x;
            s.bombs[0] = Some((s.cannon_x + 2, CANNON_Y - 2));
            let mut r = rng();
            s.tick(Input { dx: 1, fire: true }, &mut r);
            assert_eq!((s.lives, s.cannon_x, s.shot), (lives, x, None));
            s.bombs = [None; MAX_BOMBS];
            tick_until(&mut s, STAY, 100, |s| s.respawn == 0);
        }
    }
    // A finished game stands still.
    let frozen = s.clone();
    s.tick(FIRE, &mut rng());
    assert_eq!(s, frozen);
}

#[test]
fn clearing_a_wave_starts_the_next_faster_and_lower() {
    let mut s = quiet();
    s.formation.alive = [[false; COLS]; ROWS];
    s.formation.alive[5][2] = true;
    s.shields = [0; 3];
    s.bombs[3] = Some((100, 50));
    let mut r = rng();
    let mut frames = 0;
    while s.wave == 1 {
        s.tick(aim(&s, 2, ShotEnd::Invader(5, 2)), &mut r);
        frames += 1;
        assert!(frames < 5000, "the last invader was never hit");
    }
    assert_eq!(s.wave, 2);
    assert_eq!(s.score, ROW_POINTS[5]);
    assert_eq!(s.formation.count(), 36);
    assert_eq!(s.formation.y, FORMATION_Y0 + WAVE_DROP);
    assert_eq!(s.shields, [SHIELD_FULL; 3]);
    assert!(s.bombs.iter().all(|b| b.is_none()));
    assert!(march_interval(36, 2) < march_interval(36, 1));
    assert!(bomb_chance(2) > bomb_chance(1));
}

#[test]
fn the_formation_speeds_up_as_invaders_die_and_steps_down_at_the_edges() {
    let frames_per_march = |alive: usize| {
        let mut f = Formation::new(1);
        for k in alive..ROWS * COLS {
            f.alive[k / COLS][k % COLS] = false;
        }
        let mut marches = 0;
        for _ in 0..600 {
            marches += u32::from(f.frame(1));
        }
        600.0 / f64::from(marches)
    };
    let speeds: Vec<f64> = [36, 24, 12, 6, 1].into_iter().map(frames_per_march).collect();
    assert!(speeds.windows(2).all(|w| w[1] < w[0]), "frames per march {speeds:?}");
    assert_eq!(speeds[4], 1.0, "the last invader marches every frame");
    // Marching right until the edge, then one step down and back left.
    let mut f = Formation::new(1);
    let y0 = f.y;
    while f.y == y0 {
        f.frame(1);
    }
    assert_eq!(f.dir, -1);
    assert_eq!(f.y, y0 + MARCH_DY);
    assert!(f.extent().unwrap().1 <= FIELD_RIGHT);
    assert!(f.extent().unwrap().1 + MARCH_DX > FIELD_RIGHT);
}

#[test]
fn the_formation_landing_ends_the_game() {
    let mut s = quiet();
    s.formation.y = CANNON_Y - INVADER_H - 5 * ROW_SPACING - MARCH_DY + 1;
    s.formation.x = FIELD_RIGHT - INVADER_W - 5 * COL_SPACING;
    tick_until(&mut s, STAY, 100, |s| s.game_over);
    assert!(s.lives > 0);
}

#[test]
fn the_expert_state_round_trips_and_bad_vectors_are_errors() {
    let mut env = Invaders::state_features();
    env.reset(4).unwrap();
    for t in 0..400 {
        let step = env.step(&Action::Discrete(t % 6)).unwrap();
        let back = InvadersState::from_expert_obs(step.expert_obs.as_slice().unwrap()).unwrap();
        assert_eq!(&back, env.state(), "step {t}");
        if step.done() {
            break;
        }
    }
    let err = InvadersState::from_expert_obs(&[0.0; 3]).unwrap_err();
    assert!(err.contains("got 3"), "{err}");
    let mut v = env.state().to_expert_obs();
    v[5] = 0.5;
    assert!(
        InvadersState::from_expert_obs(&v)
            .unwrap_err()
            .contains("value 5 is 0.5")
    );
}

#[test]
fn pixel_observations_are_four_shared_84x84_frames_in_the_unit_range() {
    let mut env = Invaders::pixels();
    let reset = env.reset(1).unwrap();
    assert_eq!(reset.obs.shape(), &[4, 84, 84]);
    env.observation_space().check_observation(&reset.obs).unwrap();
    let frames = reset.obs.frames().unwrap();
    assert!(
        frames.iter().all(|f| Arc::ptr_eq(f, &frames[0])),
        "the reset stack repeats one frame"
    );
    let mut prev = reset.obs;
    for t in 0..50 {
        let step = env.step(&Action::Discrete(1 + t % 5)).unwrap();
        let values = step.obs.to_vec();
        assert!(values.iter().all(|v| (0.0..=1.0).contains(v)));
        assert!(values.iter().any(|&v| v > 0.5), "something is drawn");
        // The stack shifts by one: three frames are the previous observation's, not copies.
        let (a, b) = (prev.frames().unwrap(), step.obs.frames().unwrap());
        for k in 0..3 {
            assert!(Arc::ptr_eq(&a[k + 1], &b[k]), "step {t} frame {k}");
        }
        prev = step.obs;
    }
    let mut state_env = Invaders::state_features();
    let r = state_env.reset(1).unwrap();
    assert_eq!(r.obs.shape(), &[STATE_FEATURES]);
    assert!(r.obs.to_vec().iter().all(|v| (-1.0..=1.0).contains(v)));
    assert_eq!(r.expert_obs.len(), InvadersState::EXPERT_OBS_LEN);
    // The lengths the README states.
    assert_eq!((STATE_FEATURES, InvadersState::EXPERT_OBS_LEN), (74, 217));
}

#[test]
fn a_step_is_four_frames_whose_rewards_add_and_whose_last_two_are_max_pooled() {
    let mut env = Invaders::pixels();
    env.reset(2).unwrap();
    let noops = env.noops();
    assert_eq!(env.state().frame, 4 * noops);
    // Put a bomb in flight where nothing stops it, then step: the observed frame is the max of
    // frames 3 and 4 of the step, which shows the bomb although it flickers.
    env.state.bombs[0] = Some((150, 60));
    let before = env.state.clone();
    let step = env.step(&Action::Discrete(0)).unwrap();
    assert_eq!(env.state().frame, before.frame + 4);
    // The env drew frames 3 and 4 of the step; frame 4 is the state after it.
    let mut last = vec![0; WIDTH * HEIGHT];
    render::draw(env.state(), &mut last);
    assert_eq!(env.native[1], last);
    let bomb_in = |f: &[u8]| f.contains(&render::BOMB);
    assert!(env.state().bombs[0].is_some());
    assert_ne!(bomb_in(&env.native[0]), bomb_in(&env.native[1]), "bombs flicker");
    let maxed: Vec<u8> = env.native[0]
        .iter()
        .zip(&env.native[1])
        .map(|(a, b)| *a.max(b))
        .collect();
    assert!(bomb_in(&maxed));
    let mut want = vec![0u8; SIZE * SIZE];
    Preprocess::default().resize(&maxed, &mut want);
    assert_eq!(&*step.obs.frames().unwrap()[3], &want[..]);
    // The bomb's column (x = 150, 151 -> output column 79) is lit in the observed frame.
    let row = (env.state().bombs[0].unwrap().1 as usize * SIZE) / HEIGHT;
    assert!((row.saturating_sub(2)..row + 2).any(|r| want[r * SIZE + 79] > 0));
    // Rewards add over the four frames: two shots' worth cannot happen in one step, but a shot
    // that lands in frame 2 of a step counts in that step.
    let mut env = Invaders::state_features();
    env.reset(2).unwrap();
    env.state.shields = [0; 3];
    let col = 1;
    for r in 0..ROWS {
        env.state.formation.alive[r][col] = r == 0;
    }
    env.state.formation.timer = 0;
    // Bombs must not end the game before the shot lands.
    env.state.lives = 1000;
    let mut total = 0.0;
    for _ in 0..1000 {
        let input = aim(&env.state, col, ShotEnd::Invader(0, col));
        let a = match (input.dx, input.fire) {
            (0, true) => 1,
            (1, _) => 2,
            (-1, _) => 3,
            _ => 0,
        };
        total += env.step(&Action::Discrete(a)).unwrap().reward;
        if !env.state.formation.alive[0][col] {
            break;
        }
    }
    assert_eq!(total, f64::from(ROW_POINTS[0]));
}

#[test]
fn noop_starts_vary_with_the_seed_within_0_to_30() {
    let mut env = Invaders::state_features();
    let noops: Vec<u32> = (0..200)
        .map(|seed| {
            env.reset(seed).unwrap();
            env.noops()
        })
        .collect();
    assert!(noops.iter().all(|&n| n <= NOOP_MAX));
    assert!(noops.contains(&0) && noops.contains(&NOOP_MAX));
}

#[test]
fn episodes_are_truncated_at_the_cap_and_bad_actions_are_errors() {
    let mut env = Invaders::state_features().with_max_steps(5).unwrap();
    assert!(matches!(env.step(&Action::Discrete(0)), Err(EnvError::NotRunning)));
    env.reset(0).unwrap();
    for t in 0..5 {
        let step = env.step(&Action::Discrete(0)).unwrap();
        assert_eq!(step.truncated, t == 4);
    }
    assert!(matches!(env.step(&Action::Discrete(0)), Err(EnvError::NotRunning)));
    env.reset(0).unwrap();
    assert!(env.step(&Action::Discrete(6)).unwrap_err().to_string().contains("0..6"));
    assert!(env.step(&Action::Continuous(vec![0.0])).is_err());
    assert!(
        Invaders::pixels()
            .with_max_steps(0)
            .unwrap_err()
            .to_string()
            .contains("max_steps")
    );
    assert_eq!(Invaders::pixels().max_steps, MAX_STEPS);
}

/// FNV-1a over the bytes of every observation and reward.
fn trajectory_hash(kind: ObsKind) -> u64 {
    let mut hash = 0xcbf2_9ce4_8422_2325u64;
    let mut eat = |bytes: &[u8]| {
        for &b in bytes {
            hash = (hash ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3);
        }
    };
    let mut env = Invaders::new(kind);
    for seed in 0..2u64 {
        let reset = env.reset(seed).unwrap();
        for v in reset.expert_obs.to_vec() {
            eat(&v.to_bits().to_le_bytes());
        }
        for t in 0..600u64 {
            let step = env.step(&Action::Discrete(((t * 7 + seed) % 6) as usize)).unwrap();
            match step.obs.frames() {
                Some(frames) => eat(&frames[3]),
                None => step.obs.to_vec().iter().for_each(|v| eat(&v.to_bits().to_le_bytes())),
            }
            eat(&step.reward.to_bits().to_le_bytes());
            if step.done() {
                break;
            }
        }
    }
    hash
}

#[test]
fn the_same_seed_gives_a_bit_identical_trajectory() {
    const GOLDEN: [u64; 2] = [0xc25f_9a7c_0b3d_f05a, 0x79dd_c231_4b46_7625];
    let got = [trajectory_hash(ObsKind::Pixels), trajectory_hash(ObsKind::State)];
    assert_eq!(
        got,
        [trajectory_hash(ObsKind::Pixels), trajectory_hash(ObsKind::State)],
        "two runs differ"
    );
    assert_eq!(
        got, GOLDEN,
        "the Invaders trajectories changed (new hashes {got:#x?}); if the change is intended, set GOLDEN in \
         crates/il-envs/src/invaders/tests.rs to the new hashes"
    );
}

/// Mean cannon movement of one RIGHT step right after a reset (the last frame's input is a
/// no-op) with sticky probability `p`, over the seeds below `seeds` where the cannon moves on all
/// 4 frames without stickiness (it is in play and away from the walls).
fn first_right_step(p: f64, seeds: u64) -> f64 {
    let moved = |env: &mut Invaders, seed: u64| {
        env.reset(seed).unwrap();
        let x0 = env.state().cannon_x;
        env.step(&Action::Discrete(2)).unwrap();
        env.state().cannon_x - x0
    };
    let mut plain = Invaders::state_features().with_sticky_actions(0.0).unwrap();
    let mut sticky = Invaders::state_features().with_sticky_actions(p).unwrap();
    let counted: Vec<i32> = (0..seeds)
        .filter(|&seed| moved(&mut plain, seed) == 4)
        .map(|seed| moved(&mut sticky, seed))
        .collect();
    assert!(
        counted.len() as u64 > seeds / 2,
        "{} of {seeds} seeds counted",
        counted.len()
    );
    f64::from(counted.iter().sum::<i32>()) / counted.len() as f64
}

#[test]
fn sticky_frames_repeat_the_previous_input_with_probability_a_quarter() {
    // The cannon moves 1 pixel per frame it is told to. A frame is sticky with probability p and
    // then repeats the previous frame's input, so frame j of the first RIGHT step after the
    // reset's no-ops still plays NOOP with probability p^j: the expected movement over the 4
    // frames is 4 - (p + p^2 + p^3 + p^4), 3.668 for the original's p = 0.25.
    assert_eq!(Invaders::state_features().sticky_actions(), STICKY_ACTIONS);
    assert_eq!(first_right_step(1.0, 50), 0.0);
    let p: f64 = STICKY_ACTIONS;
    let want = 4.0 - (p + p * p + p.powi(3) + p.powi(4));
    let got = first_right_step(p, 4000);
    assert!((got - want).abs() < 0.04, "mean movement {got:.3}, expected {want:.3}");
    assert!(Invaders::state_features().with_sticky_actions(1.5).is_err());
}
