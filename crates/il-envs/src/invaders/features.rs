//! The compact observation of `invaders-state`: 74 values in `[-1, 1]`, positions measured from the cannon, with the game's own look-ahead of the bombs and of a shot.
//!
//! The learner must decide from these what the expert decides from the whole game state, so
//! besides the objects they carry two predictions made with the game's own rules (the ones the
//! game steps with, not the expert's choices): which first moves keep a way clear of every
//! falling bomb over the next 12 steps, and whether a shot fired now, after each move, would
//! score. Horizontal positions are taken from the cannon's middle (where its shot leaves), as
//! a fraction of the screen's width, so "the column above me" is one value near 0.

use super::expert::{safe_first_moves, shot_scores_after};
use super::forecast::FLIGHT_FRAMES;
use super::formation::march_interval;
use super::game::{
    CANNON_MAX, CANNON_MIN, CANNON_W, CANNON_Y, COLS, HEIGHT, INVADER_H, INVADER_W, InvadersState, LIVES, MAX_BOMBS,
    MYSTERY_W, ROW_POINTS, ROWS, SHIELD_COLS, SHIELD_ROWS, WIDTH,
};

/// Length of the feature vector.
pub(crate) const STATE_FEATURES: usize = 4 + 3 + 3 * MAX_BOMBS + 4 * COLS + 5 + 2 + 3 + 3 + 3 * 4;

/// The cannon's moves the look-ahead features are given for: stay, right, left (the expert's
/// order).
const MOVES: [i32; 3] = [0, 1, -1];

/// The features of a state, in this order (each in `[-1, 1]`):
/// - the cannon: x across its range, in play, lives left, wave (up to 10);
/// - the shot: in flight, x from the cannon, y;
/// - each bomb: in flight, x from the cannon, height above the cannon's row;
/// - each column's lowest invader: any alive, x from the cannon, bottom y, its points (of 30);
/// - the formation: x, y, direction, share alive, march clock;
/// - the mystery ship: crossing, x from the cannon;
/// - for each first move (stay, right, left): whether it keeps a way clear of the bombs;
/// - for each first move: whether a shot fired from there now would score;
/// - the intact share of each quarter of each shield.
pub(crate) fn features(s: &InvadersState) -> Vec<f32> {
    let (w, h) = (WIDTH as f32, HEIGHT as f32);
    let b = |x: bool| if x { 1.0 } else { 0.0 };
    let muzzle = s.cannon_x + CANNON_W / 2;
    let from_cannon = |x: i32| ((x - muzzle) as f32 / w).clamp(-1.0, 1.0);
    let mut v = Vec::with_capacity(STATE_FEATURES);
    v.extend([
        (s.cannon_x - CANNON_MIN) as f32 / (CANNON_MAX - CANNON_MIN) as f32,
        b(s.cannon_active()),
        s.lives as f32 / LIVES as f32,
        (s.wave.min(10) as f32) / 10.0,
    ]);
    let (sx, sy) = s.shot.unwrap_or((muzzle, CANNON_Y));
    v.extend([b(s.shot.is_some()), from_cannon(sx), sy as f32 / h]);
    for bomb in &s.bombs {
        let (x, y) = bomb.unwrap_or((muzzle, 0));
        v.extend([
            b(bomb.is_some()),
            from_cannon(x),
            if bomb.is_some() {
                ((CANNON_Y - y) as f32 / h).clamp(-1.0, 1.0)
            } else {
                1.0
            },
        ]);
    }
    let f = &s.formation;
    for c in 0..COLS {
        let low = f.lowest(c);
        v.extend([
            b(low.is_some()),
            from_cannon(f.col_x(c) + INVADER_W / 2),
            low.map_or(0.0, |r| (f.row_y(r) + INVADER_H) as f32 / h),
            low.map_or(0.0, |r| ROW_POINTS[r] as f32 / ROW_POINTS[0] as f32),
        ]);
    }
    v.extend([
        f.x as f32 / w,
        f.y as f32 / h,
        f.dir as f32,
        f.count() as f32 / (ROWS * COLS) as f32,
        (f.timer as f32 / march_interval(f.count(), s.wave) as f32).min(1.0),
    ]);
    let (mx, _) = s.mystery.unwrap_or((muzzle, 0));
    v.extend([b(s.mystery.is_some()), from_cannon(mx + MYSTERY_W / 2)]);
    v.extend(safe_first_moves(s).map(b));
    let forecast = s.forecast(FLIGHT_FRAMES);
    v.extend(MOVES.map(|m| b(shot_scores_after(s, &forecast, m))));
    for shield in &s.shields {
        for q in 0..4 {
            let cols = 2 * q..2 * q + 2;
            let mut intact = 0;
            for r in 0..SHIELD_ROWS {
                for c in cols.clone() {
                    intact += (shield >> (r * SHIELD_COLS + c) & 1) as u32;
                }
            }
            v.push(intact as f32 / (2 * SHIELD_ROWS) as f32);
        }
    }
    debug_assert_eq!(v.len(), STATE_FEATURES);
    v
}

#[cfg(test)]
mod tests {
    use il_core::{Action, Env, Expert, Query};

    use super::super::forecast::ShotEnd;
    use super::super::{Invaders, InvadersExpert};
    use super::*;

    /// Where the look-ahead features start: after the cannon, shot, bombs, columns, formation
    /// and mystery ship.
    const SAFE: usize = 4 + 3 + 3 * MAX_BOMBS + 4 * COLS + 5 + 2;
    const SCORES: usize = SAFE + 3;

    #[test]
    fn every_feature_stays_in_its_range_through_the_experts_and_random_play() {
        let mut env = Invaders::state_features().with_max_steps(600).unwrap();
        let mut expert = InvadersExpert;
        let mut x = 7u64;
        for seed in 0..4u64 {
            let reset = env.reset(seed).unwrap();
            let (mut obs, mut expert_obs) = (reset.obs, reset.expert_obs);
            loop {
                let values = obs.to_vec();
                assert_eq!(values.len(), STATE_FEATURES);
                assert!(
                    values.iter().all(|v| (-1.0..=1.0).contains(v)),
                    "seed {seed}: {values:?}"
                );
                let action = if seed % 2 == 0 {
                    expert
                        .label(Query {
                            obs: &obs,
                            expert_obs: &expert_obs,
                        })
                        .unwrap()
                } else {
                    x = x.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1);
                    Action::Discrete((x >> 33) as usize % 6)
                };
                let step = env.step(&action).unwrap();
                if step.done() {
                    break;
                }
                (obs, expert_obs) = (step.obs, step.expert_obs);
            }
        }
    }

    #[test]
    fn positions_are_measured_from_the_cannons_middle() {
        let mut s = InvadersState::new(100_000);
        s.cannon_x = 60;
        s.bombs[0] = Some((60 + CANNON_W / 2, 100));
        s.bombs[1] = Some((60 + CANNON_W / 2 + 16, 100));
        let v = features(&s);
        let bomb = |k: usize| &v[7 + 3 * k..10 + 3 * k];
        assert_eq!(bomb(0), [1.0, 0.0, (CANNON_Y - 100) as f32 / HEIGHT as f32]);
        assert_eq!(bomb(1)[1], 16.0 / WIDTH as f32);
        assert_eq!(bomb(2), [0.0, 0.0, 1.0], "a bomb slot not in flight");
    }

    #[test]
    fn a_bomb_about_to_fall_on_the_cannon_makes_staying_unsafe_and_either_move_safe() {
        let mut s = InvadersState::new(100_000);
        s.cannon_x = 60;
        assert_eq!(features(&s)[SAFE..SAFE + 3], [1.0, 1.0, 1.0], "nothing falls");
        s.bombs[0] = Some((s.cannon_x + CANNON_W / 2, CANNON_Y - 14));
        assert_eq!(features(&s)[SAFE..SAFE + 3], [0.0, 1.0, 1.0]);
    }

    #[test]
    fn a_shot_scores_under_an_invader_and_not_under_a_gap_in_the_formation() {
        let s = InvadersState::new(100_000);
        let ends = |x: i32| s.forecast(FLIGHT_FRAMES).shot(&s, x + CANNON_W / 2, 0).0;
        let under = (CANNON_MIN..=CANNON_MAX)
            .find(|&x| matches!(ends(x), ShotEnd::Invader(..)))
            .unwrap();
        let gap = (CANNON_MIN..=CANNON_MAX).find(|&x| ends(x) == ShotEnd::Miss).unwrap();
        let at = |x: i32| {
            let mut s = s.clone();
            s.cannon_x = x;
            features(&s)[SCORES]
        };
        assert_eq!((at(under), at(gap)), (1.0, 0.0));
        // After a move right the shot leaves one pixel to the right.
        let mut s2 = s.clone();
        s2.cannon_x = under - 1;
        assert_eq!(features(&s2)[SCORES + 1], 1.0);
    }
}
