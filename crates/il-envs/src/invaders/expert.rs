//! The scripted Invaders player: dodges bombs with a short look-ahead, lines up under the best
//! reachable target and fires when a shot would hit, all from the privileged game state.

use il_core::{Action, Expert, ExpertError, Query};

use super::forecast::{FLIGHT_FRAMES, Forecast, ShotEnd};
use super::game::{
    CANNON_MAX, CANNON_MIN, CANNON_W, INVADER_H, InvadersState, MAX_BOMBS, bomb_overlaps_cannon, bomb_speed,
};

/// Agent steps of the dodging look-ahead.
const HORIZON: usize = 12;
/// Frames per agent step (the env's frame skip).
const SKIP: usize = super::FRAME_SKIP;
/// Invaders lower than this row get a bonus of one point per pixel when choosing a target.
const URGENT_Y: i32 = 120;
/// Positions the cannon can take.
const SPAN: usize = (CANNON_MAX - CANNON_MIN + 1) as usize;

/// The scripted Invaders expert, for both `invaders` and `invaders-state`: it reads the game
/// state from `expert_obs` (see [`InvadersState::to_expert_obs`]), never the pixels, so any
/// stored state can be labelled in hindsight.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct InvadersExpert;

/// For each frame of the look-ahead (index f - 1 for frame f), the bombs' x in the cannon's rows.
type Danger = [[Option<i32>; MAX_BOMBS]; HORIZON * SKIP];

/// Each bomb's fall, pixel by pixel as the game plays it ([`InvadersState::bomb_pixel`]), on
/// the shields as they are. A fall ends at a shield or the ground; unlike the game, which checks
/// the cannon before the ground, the forecast ends at the ground first (a bomb's last pixel,
/// where it touches both the cannon's rows and the ground, is not counted as danger).
fn danger(s: &InvadersState) -> Danger {
    let mut d: Danger = [[None; MAX_BOMBS]; HORIZON * SKIP];
    let speed = bomb_speed(s.wave);
    for (k, &(bx, by)) in s
        .bombs
        .iter()
        .enumerate()
        .filter_map(|(k, b)| b.as_ref().map(|b| (k, b)))
    {
        let mut y = by;
        'fall: for frame in d.iter_mut() {
            for _ in 0..speed {
                y += 1;
                let pixel = s.bomb_pixel(bx, y);
                if pixel.on_shield() || pixel.on_ground {
                    break 'fall;
                }
                if pixel.in_cannon_rows {
                    frame[k] = Some(bx);
                }
            }
        }
    }
    d
}

/// Whether a cannon at `x` is hit (with a pixel of margin) by a bomb in frame `f` (from 1).
fn hit(d: &Danger, f: usize, x: i32) -> bool {
    d[f - 1].iter().flatten().any(|&bx| bomb_overlaps_cannon(bx, x, 1))
}

fn clamp(x: i32) -> i32 {
    x.clamp(CANNON_MIN, CANNON_MAX)
}

/// `safe[t][x]`: from position x at the start of step t, some sequence of moves avoids every
/// known bomb until the horizon. Also returns whether each first move (0, +1, -1) is safe.
fn safety(d: &Danger, x0: i32) -> (Vec<[bool; SPAN]>, [bool; 3]) {
    let mut safe = vec![[true; SPAN]; HORIZON + 1];
    let step_ok = |safe: &[[bool; SPAN]], t: usize, x: i32, m: i32| {
        (0..SKIP).all(|i| !hit(d, t * SKIP + i + 1, clamp(x + m * (i as i32 + 1))))
            && safe[t + 1][(clamp(x + m * SKIP as i32) - CANNON_MIN) as usize]
    };
    for t in (0..HORIZON).rev() {
        for xi in 0..SPAN {
            let x = CANNON_MIN + xi as i32;
            safe[t][xi] = [0, 1, -1].iter().any(|&m| step_ok(&safe, t, x, m));
        }
    }
    let first = [0, 1, -1].map(|m| step_ok(&safe, 0, x0, m));
    (safe, first)
}

/// Whether each first move of the cannon (stay, right, left) leaves some way to avoid every
/// falling bomb over the look-ahead, by the game's own fall of the bombs.
pub(crate) fn safe_first_moves(s: &InvadersState) -> [bool; 3] {
    safety(&danger(s), s.cannon_x).1
}

/// Whether a shot fired now, from where the cannon is after move `m` (0, +1, -1), would score,
/// by `forecast` (at least `FLIGHT_FRAMES` long).
pub(crate) fn shot_scores_after(s: &InvadersState, forecast: &Forecast, m: i32) -> bool {
    forecast.shot(s, clamp(s.cannon_x + m) + CANNON_W / 2, 0).0.points() > 0
}

/// The Atari action (0 NOOP, 1 FIRE, 2 RIGHT, 3 LEFT, 4 RIGHTFIRE, 5 LEFTFIRE) the expert takes.
fn act(s: &InvadersState) -> usize {
    if !s.cannon_active() {
        return 0;
    }
    let x0 = s.cannon_x;
    let d = danger(s);
    let (safe, first) = safety(&d, x0);
    let busy = s.shot_busy_frames();
    let span = (CANNON_MAX - CANNON_MIN) as usize;
    let forecast = s.forecast(span + busy as usize + FLIGHT_FRAMES);
    // The target: the best points per frame over the positions the cannon can reach safely.
    let mut best: Option<(f64, i32)> = None;
    for x in (CANNON_MIN..=CANNON_MAX).step_by(2) {
        let dist = (x - x0).unsigned_abs();
        let steps = (dist as usize).div_ceil(SKIP).min(HORIZON);
        if !safe[steps][(x - CANNON_MIN) as usize] {
            continue;
        }
        let delay = dist.max(busy);
        let (end, flight) = forecast.shot(s, x + CANNON_W / 2, delay);
        let p = end.points();
        if p == 0 {
            continue;
        }
        // Low invaders are worth more than their points: they are the ones about to land.
        let urgency = match end {
            ShotEnd::Invader(r, _) => (s.formation.row_y(r) + INVADER_H - URGENT_Y).max(0) as u32,
            _ => 0,
        };
        let value = f64::from(p + urgency) / f64::from(delay + flight + 10);
        if best.is_none_or(|(v, _)| value > v) {
            best = Some((value, x));
        }
    }
    let want = best.map_or(0, |(_, x)| (x - x0).signum());
    // Move towards the target if that is safe, else stay, else the other way.
    let order = if want == 0 { [0, 1, -1] } else { [want, 0, -want] };
    let idx = |m: i32| match m {
        0 => 0,
        1 => 1,
        _ => 2,
    };
    let m = order.into_iter().find(|&m| first[idx(m)]).unwrap_or(want);
    let fire = s.shot.is_none() && shot_scores_after(s, &forecast, m);
    match (m, fire) {
        (0, false) => 0,
        (0, true) => 1,
        (1, false) => 2,
        (1, true) => 4,
        (_, false) => 3,
        (_, true) => 5,
    }
}

impl Expert for InvadersExpert {
    fn label(&mut self, query: Query<'_>) -> Result<Action, ExpertError> {
        let v = query.expert_obs.as_slice().ok_or_else(|| {
            ExpertError::new(format!(
                "Invaders expert needs the game state vector as expert_obs, got stacked frames of shape {:?}",
                query.expert_obs.shape()
            ))
        })?;
        let state = InvadersState::from_expert_obs(v).map_err(|e| ExpertError::new(format!("Invaders expert: {e}")))?;
        Ok(Action::Discrete(act(&state)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::invaders::game::{BOMB_H, CANNON_H, CANNON_Y, COLS, Input, ROWS};
    use crate::invaders::{Invaders, MAX_STEPS, ObsKind};
    use il_core::rand::{RngExt, SeedableRng};
    use il_core::{Env, EpisodeLimits, Observation, SeededRng, run_episode};

    fn label(s: &InvadersState) -> usize {
        let obs = Observation::vector(s.to_expert_obs());
        let a = InvadersExpert.label(Query {
            obs: &obs,
            expert_obs: &obs,
        });
        a.unwrap().as_discrete().unwrap()
    }

    #[test]
    fn the_look_ahead_sees_the_bombs_where_the_game_moves_them() {
        // The cannon is away (no hits, no new bombs) for longer than the look-ahead; three bombs
        // fall: onto the middle shield, freely to the ground, and through the cannon's rows now.
        let mut s = InvadersState::new(100_000);
        s.respawn = 60;
        s.bombs[0] = Some((SHIELD_MIDDLE_X, 140));
        s.bombs[1] = Some((60, 150));
        s.bombs[2] = Some((100, CANNON_Y - 2));
        let d = danger(&s);
        let mut game = s.clone();
        let mut rng = SeededRng::seed_from_u64(0);
        let (mut seen_in_rows, mut seen_gone) = ([false; MAX_BOMBS], [false; MAX_BOMBS]);
        for f in 1..=HORIZON * SKIP {
            let before = game.bombs;
            game.tick(Input::from_action(0), &mut rng);
            for k in 0..3 {
                match (before[k], game.bombs[k]) {
                    (Some(_), Some((x, y))) => {
                        let in_rows = y + BOMB_H > CANNON_Y && y < CANNON_Y + CANNON_H;
                        if in_rows {
                            assert_eq!(d[f - 1][k], Some(x), "bomb {k} in frame {f}");
                            seen_in_rows[k] = true;
                        }
                    }
                    (None, None) => {
                        assert_eq!(d[f - 1][k], None, "bomb {k} is gone by frame {f}");
                        seen_gone[k] = true;
                    }
                    _ => {}
                }
            }
        }
        // The shield stopped bomb 0 before the cannon's rows; the others passed them and hit the ground.
        assert_eq!(seen_in_rows[..3], [false, true, true]);
        assert_eq!(seen_gone[..3], [true, true, true]);
        assert!(d.iter().all(|frame| frame[0].is_none()));
    }

    /// A column over the middle shield (left edge 72), away from its arch.
    const SHIELD_MIDDLE_X: i32 = 72 + 2;

    #[test]
    fn it_dodges_a_bomb_and_fires_when_a_shot_would_hit() {
        let mut s = InvadersState::new(100_000);
        s.cannon_x = 60;
        s.bombs[0] = Some((s.cannon_x + 3, CANNON_Y - 14));
        let a = label(&s);
        assert!([2, 3, 4, 5].contains(&a), "stays under a bomb: action {a}");
        // Nothing falling, a shot fired now would hit: fire (possibly while moving).
        let mut s = InvadersState::new(100_000);
        let x = (CANNON_MIN..=CANNON_MAX)
            .find(|&x| matches!(s.predict_shot(x + CANNON_W / 2, 1).0, ShotEnd::Invader(..)))
            .unwrap();
        s.cannon_x = x;
        let a = label(&s);
        assert!([1, 4, 5].contains(&a), "does not fire with a hit lined up: action {a}");
        // A shot in flight: no fire.
        s.shot = Some((x + 3, 100));
        assert!([0, 2, 3].contains(&label(&s)));
        // Away after a hit: nothing to do.
        s.respawn = 10;
        assert_eq!(label(&s), 0);
    }

    #[test]
    fn pool_states_are_labelled_in_hindsight_from_the_stored_game_state() {
        // Roll the pixel env out with a fixed action pattern, keep every (obs, expert_obs), and
        // label them afterwards in reverse order: the labels are those of the moment, and the
        // state variant's expert_obs is the same game.
        let mut pixels = Invaders::pixels();
        let mut state = Invaders::state_features();
        let mut pool = vec![];
        let r = pixels.reset(11).unwrap();
        let rs = state.reset(11).unwrap();
        assert_eq!(r.expert_obs, rs.expert_obs);
        let (mut obs, mut expert_obs) = (r.obs, r.expert_obs);
        let mut expert = InvadersExpert;
        for t in 0..300usize {
            let now = expert
                .label(Query {
                    obs: &obs,
                    expert_obs: &expert_obs,
                })
                .unwrap();
            pool.push((obs.clone(), expert_obs.clone(), now));
            let a = Action::Discrete((t * 5 + t / 7) % 6);
            let step = pixels.step(&a).unwrap();
            let step_s = state.step(&a).unwrap();
            assert_eq!(step.expert_obs, step_s.expert_obs, "step {t}");
            if step.done() {
                break;
            }
            (obs, expert_obs) = (step.obs, step.expert_obs);
        }
        assert!(pool.len() > 100);
        for (obs, expert_obs, then) in pool.iter().rev() {
            assert_eq!(obs.shape(), &[4, 84, 84]);
            assert_eq!(&InvadersExpert.label(Query { obs, expert_obs }).unwrap(), then);
        }
        let actions: std::collections::BTreeSet<usize> = pool.iter().filter_map(|p| p.2.as_discrete()).collect();
        assert!(actions.len() >= 4, "the expert uses few actions: {actions:?}");
    }

    #[test]
    fn a_malformed_state_is_an_error_not_a_panic() {
        let error_for = |obs: &Observation| {
            InvadersExpert
                .label(Query { obs, expert_obs: obs })
                .unwrap_err()
                .to_string()
        };
        let err = error_for(&Observation::vector(vec![0.0; 5]));
        assert!(err.contains("got 5"), "{err}");
        let mut env = Invaders::pixels();
        let r = env.reset(0).unwrap();
        let err = error_for(&r.obs);
        assert!(err.contains("stacked frames"), "{err}");
        let mut v = r.expert_obs.to_vec();
        v[0] = f32::NAN;
        let err = error_for(&Observation::vector(v));
        assert!(err.contains("value 0"), "{err}");
        assert_eq!(ROWS * COLS, 36);
    }

    /// Mean score and length of `episodes` episodes from seed 1000 on, capped at `max_steps`.
    fn mean_score(expert: bool, episodes: u64, max_steps: usize) -> (f64, f64) {
        let mut env = Invaders::new(ObsKind::State).with_max_steps(max_steps).unwrap();
        let mut rng = SeededRng::seed_from_u64(5);
        let (mut total, mut length) = (0.0, 0.0);
        for seed in 1000..1000 + episodes {
            let ep = run_episode(&mut env, seed, EpisodeLimits::default(), "eval", |v| {
                Ok(if expert {
                    InvadersExpert.label(v.query()).unwrap()
                } else {
                    Action::Discrete(rng.random_range(0..6))
                })
            })
            .unwrap();
            total += ep.total_reward;
            length += ep.length as f64;
        }
        (total / episodes as f64, length / episodes as f64)
    }

    #[test]
    fn the_expert_beats_a_random_policy_by_a_wide_margin() {
        // 24 seeds, capped at 2,000 steps (8,000 frames) so the test stays fast; the full-length
        // figures are in the il-envs README.
        let (expert, expert_len) = mean_score(true, 24, 2000);
        let (random, random_len) = mean_score(false, 24, 2000);
        println!("expert {expert:.1} ({expert_len:.0} steps), random {random:.1} ({random_len:.0} steps)");
        // Measured 2026-12-15 with the original's sticky actions (p = 0.25): expert 4270.0,
        // random 189.8 (22x); without them the expert scored 6719.8.
        assert!(
            expert > 15.0 * random && expert > random + 3000.0,
            "expert {expert} vs random {random} (measured 4270.0 vs 189.8)"
        );
        assert!(expert_len > random_len);
    }

    #[test]
    #[ignore = "slow: 30 uncapped episodes each; CI's slow step runs it with --include-ignored"]
    fn full_length_expert_and_random_scores() {
        // 30 uncapped episodes of each (seeds 1000..1030), the README's figures.
        let (expert, expert_len) = mean_score(true, 30, MAX_STEPS);
        let (random, random_len) = mean_score(false, 30, MAX_STEPS);
        println!(
            "30 full episodes: expert {expert:.1} ({expert_len:.1} steps), random {random:.1} ({random_len:.1} steps)"
        );
        // Measured 2026-12-15 on seeds 1000..1030 with the original's sticky actions: expert
        // 4477.5 (1502.6 steps), random 207.7 (402.4 steps), 22x; without them 13,549.7 vs 148.7.
        assert!(
            expert > 15.0 * random,
            "expert {expert} vs random {random} (measured 4477.5 vs 207.7)"
        );
    }
}
