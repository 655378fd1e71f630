//! The expert observation of Invaders: the whole game state as a vector of small integers, and back.

use super::formation::Formation;
use super::game::{COLS, InvadersState, MAX_BOMBS, ROWS, SHIELD_COLS, SHIELD_ROWS};

impl InvadersState {
    /// Length of [`to_expert_obs`](Self::to_expert_obs)'s vector.
    pub const EXPERT_OBS_LEN: usize = 13 + 3 * MAX_BOMBS + 6 + ROWS * COLS + 3 * SHIELD_ROWS * SHIELD_COLS;

    /// The whole state as an f32 vector (every value is a small integer, exact in f32): the
    /// expert's observation.
    pub fn to_expert_obs(&self) -> Vec<f32> {
        let mut v = Vec::with_capacity(Self::EXPERT_OBS_LEN);
        let b = |x: bool| if x { 1.0 } else { 0.0 };
        let (sx, sy) = self.shot.unwrap_or((0, 0));
        v.extend([
            self.frame as f32,
            self.score as f32,
            self.lives as f32,
            self.wave as f32,
            b(self.game_over),
            self.cannon_x as f32,
            self.respawn as f32,
            b(self.shot.is_some()),
            sx as f32,
            sy as f32,
        ]);
        let (mx, md) = self.mystery.unwrap_or((0, 0));
        v.extend([b(self.mystery.is_some()), mx as f32, md as f32]);
        for bomb in &self.bombs {
            let (x, y) = bomb.unwrap_or((0, 0));
            v.extend([b(bomb.is_some()), x as f32, y as f32]);
        }
        let f = &self.formation;
        v.extend([
            f.x as f32,
            f.y as f32,
            f.dir as f32,
            f.timer as f32,
            b(f.pose),
            self.mystery_timer as f32,
        ]);
        v.extend(f.alive.iter().flatten().map(|&a| b(a)));
        for s in &self.shields {
            v.extend((0..SHIELD_ROWS * SHIELD_COLS).map(|bit| b(s >> bit & 1 == 1)));
        }
        debug_assert_eq!(v.len(), Self::EXPERT_OBS_LEN);
        v
    }

    /// Decodes [`to_expert_obs`](Self::to_expert_obs); fails with a message naming what is wrong.
    pub fn from_expert_obs(v: &[f32]) -> Result<Self, String> {
        if v.len() != Self::EXPERT_OBS_LEN {
            return Err(format!(
                "an Invaders state has {} values, got {}",
                Self::EXPERT_OBS_LEN,
                v.len()
            ));
        }
        if let Some(i) = v
            .iter()
            .position(|x| !x.is_finite() || x.fract() != 0.0 || x.abs() > 1.6e7)
        {
            return Err(format!("Invaders state value {i} is {}, not a small integer", v[i]));
        }
        let int = |i: usize| v[i] as i32;
        let uint = |i: usize| v[i].max(0.0) as u32;
        let flag = |i: usize| v[i] != 0.0;
        let mut bombs = [None; MAX_BOMBS];
        for (k, bomb) in bombs.iter_mut().enumerate() {
            let i = 13 + 3 * k;
            *bomb = flag(i).then(|| (int(i + 1), int(i + 2)));
        }
        let i = 13 + 3 * MAX_BOMBS;
        let mut alive = [[false; COLS]; ROWS];
        for (k, a) in alive.iter_mut().flatten().enumerate() {
            *a = flag(i + 6 + k);
        }
        let dir = int(i + 2);
        if dir != 1 && dir != -1 {
            return Err(format!("Invaders formation direction is {dir}, not -1 or 1"));
        }
        let mut shields = [0u64; 3];
        let base = i + 6 + ROWS * COLS;
        for (s, bits) in shields.iter_mut().enumerate() {
            for bit in 0..SHIELD_ROWS * SHIELD_COLS {
                if flag(base + s * SHIELD_ROWS * SHIELD_COLS + bit) {
                    *bits |= 1 << bit;
                }
            }
        }
        Ok(InvadersState {
            frame: uint(0),
            score: uint(1),
            lives: uint(2),
            wave: uint(3).max(1),
            game_over: flag(4),
            cannon_x: int(5),
            respawn: uint(6),
            shot: flag(7).then(|| (int(8), int(9))),
            mystery: flag(10).then(|| (int(11), int(12))),
            bombs,
            formation: Formation {
                x: int(i),
                y: int(i + 1),
                dir,
                timer: uint(i + 3),
                pose: flag(i + 4),
                alive,
            },
            mystery_timer: uint(i + 5),
            shields,
        })
    }
}
