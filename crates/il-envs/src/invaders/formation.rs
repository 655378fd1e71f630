//! The marching formation of Invaders: which invaders live, where the formation is, and its march.

use super::game::{
    COL_SPACING, COLS, FIELD_LEFT, FIELD_RIGHT, FORMATION_X0, FORMATION_Y0, INVADER_H, INVADER_W, MARCH_DX, MARCH_DY,
    ROW_SPACING, ROWS, WAVE_DROP, WAVE_DROP_MAX,
};

/// Frames between two marches of the formation: fewer invaders and later waves march faster.
pub(crate) fn march_interval(alive: u32, wave: u32) -> u32 {
    let faster = wave.saturating_sub(1).min(4);
    (alive / 2 + 1).saturating_sub(faster).max(1)
}

/// The marching formation.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Formation {
    /// Left edge of column 0.
    pub x: i32,
    /// Top edge of row 0.
    pub y: i32,
    /// Marching direction, -1 or +1.
    pub dir: i32,
    /// Frames since the last march.
    pub timer: u32,
    /// Animation pose (flips on every march).
    pub pose: bool,
    /// Which invaders are alive, `alive[row][col]`, row 0 at the top.
    pub alive: [[bool; COLS]; ROWS],
}

impl Formation {
    /// A full formation at the start of `wave`.
    pub(crate) fn new(wave: u32) -> Self {
        let drop = wave.saturating_sub(1).min(WAVE_DROP_MAX as u32) as i32 * WAVE_DROP;
        Formation {
            x: FORMATION_X0,
            y: FORMATION_Y0 + drop,
            dir: 1,
            timer: 0,
            pose: false,
            alive: [[true; COLS]; ROWS],
        }
    }

    /// Number of invaders alive.
    pub fn count(&self) -> u32 {
        self.alive.iter().flatten().filter(|&&a| a).count() as u32
    }

    /// Left edge of column `c`.
    pub(crate) fn col_x(&self, c: usize) -> i32 {
        self.x + c as i32 * COL_SPACING
    }

    /// Top edge of row `r`.
    pub(crate) fn row_y(&self, r: usize) -> i32 {
        self.y + r as i32 * ROW_SPACING
    }

    /// The lowest living invader's row in column `c`.
    pub(crate) fn lowest(&self, c: usize) -> Option<usize> {
        (0..ROWS).rev().find(|&r| self.alive[r][c])
    }

    /// The invader whose bounding box holds pixel `(px, py)`, if it is alive.
    pub(crate) fn invader_at(&self, px: i32, py: i32) -> Option<(usize, usize)> {
        let (dx, dy) = (px - self.x, py - self.y);
        if dx < 0 || dy < 0 || dx % COL_SPACING >= INVADER_W || dy % ROW_SPACING >= INVADER_H {
            return None;
        }
        let (c, r) = ((dx / COL_SPACING) as usize, (dy / ROW_SPACING) as usize);
        (r < ROWS && c < COLS && self.alive[r][c]).then_some((r, c))
    }

    /// Pixel span `[left, right)` of the living columns.
    pub(crate) fn extent(&self) -> Option<(i32, i32)> {
        let first = (0..COLS).find(|&c| self.lowest(c).is_some())?;
        let last = (0..COLS).rev().find(|&c| self.lowest(c).is_some())?;
        Some((self.col_x(first), self.col_x(last) + INVADER_W))
    }

    /// One past the bottom row of the lowest living invader.
    pub(crate) fn bottom(&self) -> Option<i32> {
        (0..ROWS)
            .rev()
            .find(|&r| self.alive[r].iter().any(|&a| a))
            .map(|r| self.row_y(r) + INVADER_H)
    }

    /// Advances the march clock by one frame; returns whether the formation moved.
    pub(crate) fn frame(&mut self, wave: u32) -> bool {
        self.timer += 1;
        if self.timer < march_interval(self.count(), wave) {
            return false;
        }
        self.timer = 0;
        self.pose = !self.pose;
        let Some((left, right)) = self.extent() else {
            return false;
        };
        let blocked = if self.dir > 0 {
            right + MARCH_DX > FIELD_RIGHT
        } else {
            left - MARCH_DX < FIELD_LEFT
        };
        if blocked {
            self.y += MARCH_DY;
            self.dir = -self.dir;
        } else {
            self.x += self.dir * MARCH_DX;
        }
        true
    }
}
