//! The look-ahead of Invaders: the formation and the mystery ship frame by frame, and where a shot would end.

use super::formation::Formation;
use super::game::{
    CANNON_Y, HEIGHT, InvadersState, MYSTERY_POINTS, MYSTERY_W, ROW_POINTS, SHOT_H, SHOT_SPEED, SHOT_TOP, WIDTH,
};

/// Where a shot fired now would end, as `InvadersState::predict_shot` predicts it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum ShotEnd {
    /// It would destroy the invader at `(row, col)`.
    Invader(usize, usize),
    /// It would destroy the mystery ship.
    Mystery,
    /// It would erode a shield.
    Shield,
    /// It would leave the top of the playfield.
    Miss,
}

impl ShotEnd {
    /// The points the game scores for a shot that ends here.
    pub(crate) fn points(self) -> u32 {
        match self {
            ShotEnd::Invader(r, _) => ROW_POINTS[r],
            ShotEnd::Mystery => MYSTERY_POINTS,
            ShotEnd::Shield | ShotEnd::Miss => 0,
        }
    }
}

/// Most frames a shot can fly before it leaves the playfield.
pub(crate) const FLIGHT_FRAMES: usize = (CANNON_Y - SHOT_TOP) as usize / SHOT_SPEED as usize + 2;

/// The formation and the mystery ship frame by frame ahead of a state (index k: after k frames),
/// assuming nothing is hit.
#[derive(Clone, Debug)]
pub(crate) struct Forecast {
    /// The formation after each frame.
    pub(crate) formation: Vec<Formation>,
    /// The mystery ship after each frame.
    pub(crate) mystery: Vec<Option<(i32, i32)>>,
}

impl Forecast {
    /// Where a shot fired from column `x` in frame `delay + 1` would end, and after how many
    /// frames; the shields are taken as they are in `state`. In each frame the shot moves
    /// before the formation does, as in [`InvadersState::tick`]. A forecast too short for the
    /// whole flight reports [`ShotEnd::Miss`] at its end.
    pub(crate) fn shot(&self, state: &InvadersState, x: i32, delay: u32) -> (ShotEnd, u32) {
        let mut y = CANNON_Y - SHOT_H;
        let mut k = delay as usize;
        let mut frames = 0;
        while k < self.formation.len() {
            frames += 1;
            let (f, mystery) = (&self.formation[k], self.mystery[k]);
            for _ in 0..SHOT_SPEED {
                y -= 1;
                if InvadersState::mystery_at(mystery, x, y) {
                    return (ShotEnd::Mystery, frames);
                }
                if let Some((r, c)) = f.invader_at(x, y) {
                    return (ShotEnd::Invader(r, c), frames);
                }
                if state.shield_at(x, y) {
                    return (ShotEnd::Shield, frames);
                }
                if y < SHOT_TOP {
                    return (ShotEnd::Miss, frames);
                }
            }
            k += 1;
        }
        (ShotEnd::Miss, frames)
    }
}

impl InvadersState {
    /// Where a shot fired from column `x` after `delay` more frames would end, and how many
    /// frames after it is fired (see [`Forecast::shot`]).
    #[cfg(test)]
    pub(crate) fn predict_shot(&self, x: i32, delay: u32) -> (ShotEnd, u32) {
        self.forecast(delay as usize + FLIGHT_FRAMES).shot(self, x, delay)
    }

    /// The formation and the mystery ship over the next `frames` frames, as they go on without
    /// hits: what the expert aims with.
    pub(crate) fn forecast(&self, frames: usize) -> Forecast {
        let mut formation = Vec::with_capacity(frames + 1);
        let mut mystery = Vec::with_capacity(frames + 1);
        let (mut f, mut m) = (self.formation, self.mystery);
        formation.push(f);
        mystery.push(m);
        for _ in 0..frames {
            f.frame(self.wave);
            m = m.and_then(|(mx, d)| {
                let mx = mx + d;
                (mx > -MYSTERY_W && mx < WIDTH as i32).then_some((mx, d))
            });
            formation.push(f);
            mystery.push(m);
        }
        Forecast { formation, mystery }
    }

    /// Frames until the shot in flight ends (0 if none), by the same prediction.
    pub(crate) fn shot_busy_frames(&self) -> u32 {
        let Some((x, mut y)) = self.shot else { return 0 };
        let mut f = self.formation;
        for frames in 1..=HEIGHT as u32 {
            for _ in 0..SHOT_SPEED {
                y -= 1;
                if Self::mystery_at(self.mystery, x, y)
                    || f.invader_at(x, y).is_some()
                    || self.shield_at(x, y)
                    || y < SHOT_TOP
                {
                    return frames;
                }
            }
            f.frame(self.wave);
        }
        HEIGHT as u32
    }
}
