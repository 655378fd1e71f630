//! The rules of Invaders, one 60 Hz frame at a time, on the privileged game state.
//!
//! Coordinates are native pixels of the 160 × 210 playfield, x to the right and y downwards.
//! Everything that decides the game lives in [`InvadersState`]; the only randomness (bomb drops,
//! the mystery ship) comes from the RNG passed to [`InvadersState::tick`], so the state alone is
//! what the expert needs and what `expert_obs` encodes.

use il_core::SeededRng;
use il_core::rand::RngExt;

/// Playfield width, native pixels.
pub const WIDTH: usize = 160;
/// Playfield height, native pixels.
pub const HEIGHT: usize = 210;
/// Rows of the formation.
pub const ROWS: usize = 6;
/// Columns of the formation.
pub const COLS: usize = 6;
/// Points of an invader by row, top row first (bottom to top: 5, 10, 15, 20, 25, 30).
pub const ROW_POINTS: [u32; ROWS] = [30, 25, 20, 15, 10, 5];
/// Invader bounding box width.
pub const INVADER_W: i32 = 8;
/// Invader bounding box height.
pub const INVADER_H: i32 = 8;
/// Horizontal distance between the left edges of neighbouring columns.
pub const COL_SPACING: i32 = 16;
/// Vertical distance between the top edges of neighbouring rows.
pub const ROW_SPACING: i32 = 14;
/// The formation's left edge at the start of a wave.
pub const FORMATION_X0: i32 = 24;
/// The top row's y at the start of the first wave.
pub const FORMATION_Y0: i32 = 31;
/// How much lower each later wave starts (up to [`WAVE_DROP_MAX`] waves).
pub const WAVE_DROP: i32 = 8;
/// Waves after which the start height stops dropping.
pub const WAVE_DROP_MAX: i32 = 4;
/// Leftmost pixel an invader or the cannon may occupy.
pub const FIELD_LEFT: i32 = 8;
/// One past the rightmost pixel an invader or the cannon may occupy.
pub const FIELD_RIGHT: i32 = 152;
/// Sideways step of one march.
pub const MARCH_DX: i32 = 2;
/// Step down at an edge.
pub const MARCH_DY: i32 = 8;
/// The cannon's top row.
pub const CANNON_Y: i32 = 185;
/// Cannon width.
pub const CANNON_W: i32 = 7;
/// Cannon height.
pub const CANNON_H: i32 = 8;
/// The cannon's left edge at the start and after a lost life.
pub const CANNON_X0: i32 = 36;
/// Smallest cannon x (left edge).
pub const CANNON_MIN: i32 = FIELD_LEFT;
/// Largest cannon x (left edge).
pub const CANNON_MAX: i32 = FIELD_RIGHT - CANNON_W;
/// The ground line's row.
pub const GROUND_Y: i32 = 195;
/// Height of the player's shot (1 pixel wide).
pub const SHOT_H: i32 = 4;
/// Pixels the player's shot rises per frame.
pub const SHOT_SPEED: i32 = 4;
/// Shots above this row leave the playfield (the score is drawn above it).
pub const SHOT_TOP: i32 = 12;
/// Bomb width.
pub const BOMB_W: i32 = 2;
/// Bomb height.
pub const BOMB_H: i32 = 4;
/// Most bombs in flight at once, over all waves (the size of the bomb array).
pub const MAX_BOMBS: usize = 6;
/// Left edges of the three shields.
pub const SHIELD_XS: [i32; 3] = [28, 72, 116];
/// The shields' top row.
pub const SHIELD_Y: i32 = 157;
/// Side of one shield block, pixels.
pub const SHIELD_BLOCK: i32 = 2;
/// Blocks across a shield.
pub const SHIELD_COLS: usize = 8;
/// Blocks down a shield.
pub const SHIELD_ROWS: usize = 6;
/// Shield width, pixels.
pub const SHIELD_W: i32 = SHIELD_COLS as i32 * SHIELD_BLOCK;
/// Shield height, pixels.
pub const SHIELD_H: i32 = SHIELD_ROWS as i32 * SHIELD_BLOCK;
/// The mystery ship's top row.
pub const MYSTERY_Y: i32 = 14;
/// Mystery ship width.
pub const MYSTERY_W: i32 = 16;
/// Mystery ship height.
pub const MYSTERY_H: i32 = 7;
/// Points for the mystery ship.
pub const MYSTERY_POINTS: u32 = 200;
/// Frames between two mystery ships: drawn uniformly from this range.
pub const MYSTERY_GAP: std::ops::Range<u32> = 600..1200;
/// Lives at the start.
pub const LIVES: u32 = 3;
/// Frames the cannon is away after a hit (no input, no hits, no new bombs).
pub const RESPAWN_FRAMES: u32 = 64;

/// The intact shape of a shield: blocks row by row, bit `r * 8 + c`; rounded top corners and an
/// arch in the bottom middle.
pub const SHIELD_FULL: u64 = {
    let mut bits = 0u64;
    let mut r = 0;
    while r < SHIELD_ROWS {
        let mut c = 0;
        while c < SHIELD_COLS {
            let corner = r == 0 && (c == 0 || c == SHIELD_COLS - 1);
            let arch = r >= SHIELD_ROWS - 2 && (c == 3 || c == 4);
            if !corner && !arch {
                bits |= 1 << (r * SHIELD_COLS + c);
            }
            c += 1;
        }
        r += 1;
    }
    bits
};

/// Frames between two marches of the formation: fewer invaders and later waves march faster.
pub fn march_interval(alive: u32, wave: u32) -> u32 {
    let faster = wave.saturating_sub(1).min(4);
    (alive / 2 + 1).saturating_sub(faster).max(1)
}

/// Most bombs in flight at once in `wave`.
pub fn max_bombs(wave: u32) -> usize {
    (3 + wave.saturating_sub(1) as usize / 2).min(MAX_BOMBS)
}

/// Pixels a bomb falls per frame in `wave`.
pub fn bomb_speed(wave: u32) -> i32 {
    (2 + wave.saturating_sub(1) as i32 / 3).min(4)
}

/// Chance per frame that a bomb is dropped (when fewer than [`max_bombs`] are in flight).
pub fn bomb_chance(wave: u32) -> f32 {
    (0.03 + 0.01 * wave.saturating_sub(1) as f32).min(0.12)
}

/// The input of one frame: a sideways move and the fire button.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Input {
    /// -1 left, 0 stay, +1 right.
    pub dx: i32,
    /// The fire button is held.
    pub fire: bool,
}

impl Input {
    /// The input of Atari action `a` (NOOP, FIRE, RIGHT, LEFT, RIGHTFIRE, LEFTFIRE).
    pub fn from_action(a: usize) -> Self {
        let (dx, fire) = match a {
            1 => (0, true),
            2 => (1, false),
            3 => (-1, false),
            4 => (1, true),
            5 => (-1, true),
            _ => (0, false),
        };
        Input { dx, fire }
    }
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
    pub fn new(wave: u32) -> Self {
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
    pub fn col_x(&self, c: usize) -> i32 {
        self.x + c as i32 * COL_SPACING
    }

    /// Top edge of row `r`.
    pub fn row_y(&self, r: usize) -> i32 {
        self.y + r as i32 * ROW_SPACING
    }

    /// The lowest living invader's row in column `c`.
    pub fn lowest(&self, c: usize) -> Option<usize> {
        (0..ROWS).rev().find(|&r| self.alive[r][c])
    }

    /// The invader whose bounding box holds pixel `(px, py)`, if it is alive.
    pub fn invader_at(&self, px: i32, py: i32) -> Option<(usize, usize)> {
        let (dx, dy) = (px - self.x, py - self.y);
        if dx < 0 || dy < 0 || dx % COL_SPACING >= INVADER_W || dy % ROW_SPACING >= INVADER_H {
            return None;
        }
        let (c, r) = ((dx / COL_SPACING) as usize, (dy / ROW_SPACING) as usize);
        (r < ROWS && c < COLS && self.alive[r][c]).then_some((r, c))
    }

    /// Pixel span `[left, right)` of the living columns.
    pub fn extent(&self) -> Option<(i32, i32)> {
        let first = (0..COLS).find(|&c| self.lowest(c).is_some())?;
        let last = (0..COLS).rev().find(|&c| self.lowest(c).is_some())?;
        Some((self.col_x(first), self.col_x(last) + INVADER_W))
    }

    /// One past the bottom row of the lowest living invader.
    pub fn bottom(&self) -> Option<i32> {
        (0..ROWS)
            .rev()
            .find(|&r| self.alive[r].iter().any(|&a| a))
            .map(|r| self.row_y(r) + INVADER_H)
    }

    /// Advances the march clock by one frame; returns whether the formation moved.
    pub fn frame(&mut self, wave: u32) -> bool {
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

/// Where a shot fired now would end, as [`InvadersState::predict_shot`] predicts it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ShotEnd {
    /// It would destroy the invader at `(row, col)`.
    Invader(usize, usize),
    /// It would destroy the mystery ship.
    Mystery,
    /// It would erode a shield.
    Shield,
    /// It would leave the top of the playfield.
    Miss,
}

/// Most frames a shot can fly before it leaves the playfield.
pub const FLIGHT_FRAMES: usize = (CANNON_Y - SHOT_TOP) as usize / SHOT_SPEED as usize + 2;

/// The formation and the mystery ship frame by frame ahead of a state (index k: after k frames),
/// assuming nothing is hit.
#[derive(Clone, Debug)]
pub struct Forecast {
    /// The formation after each frame.
    pub formation: Vec<Formation>,
    /// The mystery ship after each frame.
    pub mystery: Vec<Option<(i32, i32)>>,
}

impl Forecast {
    /// Where a shot fired from column `x` in frame `delay + 1` would end, and after how many
    /// frames; the shields are taken as they are in `state`. In each frame the shot moves
    /// before the formation does, as in [`InvadersState::tick`]. A forecast too short for the
    /// whole flight reports [`ShotEnd::Miss`] at its end.
    pub fn shot(&self, state: &InvadersState, x: i32, delay: u32) -> (ShotEnd, u32) {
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

/// The whole game state: what decides the game, apart from the RNG.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct InvadersState {
    /// Frames played since the reset.
    pub frame: u32,
    /// Score so far.
    pub score: u32,
    /// Lives left.
    pub lives: u32,
    /// The current wave, from 1.
    pub wave: u32,
    /// The game is over (no lives left, or the formation landed).
    pub game_over: bool,
    /// The cannon's left edge.
    pub cannon_x: i32,
    /// Frames until the cannon is back after a hit (0: it is in play).
    pub respawn: u32,
    /// The player's shot: top pixel `(x, y)`.
    pub shot: Option<(i32, i32)>,
    /// The bombs in flight: top-left pixel `(x, y)`.
    pub bombs: [Option<(i32, i32)>; MAX_BOMBS],
    /// The formation.
    pub formation: Formation,
    /// The mystery ship: left edge and direction.
    pub mystery: Option<(i32, i32)>,
    /// Frames until the next mystery ship appears (while none is crossing).
    pub mystery_timer: u32,
    /// The shields' intact blocks, bit `r * 8 + c` (see [`SHIELD_FULL`]).
    pub shields: [u64; 3],
}

impl InvadersState {
    /// The state at the start of a game; `mystery_timer` comes from the episode's RNG.
    pub fn new(mystery_timer: u32) -> Self {
        InvadersState {
            frame: 0,
            score: 0,
            lives: LIVES,
            wave: 1,
            game_over: false,
            cannon_x: CANNON_X0,
            respawn: 0,
            shot: None,
            bombs: [None; MAX_BOMBS],
            formation: Formation::new(1),
            mystery: None,
            mystery_timer,
            shields: [SHIELD_FULL; 3],
        }
    }

    /// The shield block under pixel `(px, py)`: `(shield, bit)`, intact or not.
    pub fn shield_block(px: i32, py: i32) -> Option<(usize, u32)> {
        let ly = py - SHIELD_Y;
        if !(0..SHIELD_H).contains(&ly) {
            return None;
        }
        SHIELD_XS.iter().enumerate().find_map(|(s, &sx)| {
            let lx = px - sx;
            (0..SHIELD_W).contains(&lx).then(|| {
                (
                    s,
                    (ly / SHIELD_BLOCK) as u32 * SHIELD_COLS as u32 + (lx / SHIELD_BLOCK) as u32,
                )
            })
        })
    }

    /// Whether pixel `(px, py)` lies on an intact shield block.
    pub fn shield_at(&self, px: i32, py: i32) -> bool {
        Self::shield_block(px, py).is_some_and(|(s, bit)| self.shields[s] >> bit & 1 == 1)
    }

    /// Erodes the shield block under `(px, py)`; returns whether there was one.
    fn erode(&mut self, px: i32, py: i32) -> bool {
        match Self::shield_block(px, py) {
            Some((s, bit)) if self.shields[s] >> bit & 1 == 1 => {
                self.shields[s] &= !(1 << bit);
                true
            }
            _ => false,
        }
    }

    /// Whether the mystery ship covers pixel `(px, py)`.
    fn mystery_at(mystery: Option<(i32, i32)>, px: i32, py: i32) -> bool {
        mystery.is_some_and(|(mx, _)| {
            (mx..mx + MYSTERY_W).contains(&px) && (MYSTERY_Y..MYSTERY_Y + MYSTERY_H).contains(&py)
        })
    }

    /// The cannon is in play (not away after a hit, game not over).
    pub fn cannon_active(&self) -> bool {
        self.respawn == 0 && !self.game_over
    }

    /// Plays one frame with `input`; returns the points scored in it.
    pub fn tick(&mut self, input: Input, rng: &mut SeededRng) -> u32 {
        if self.game_over {
            return 0;
        }
        self.frame += 1;
        let before = self.score;
        // The cannon moves, then fires from where it now is.
        if self.respawn > 0 {
            self.respawn -= 1;
        } else {
            self.cannon_x = (self.cannon_x + input.dx.signum()).clamp(CANNON_MIN, CANNON_MAX);
            if input.fire && self.shot.is_none() {
                self.shot = Some((self.cannon_x + CANNON_W / 2, CANNON_Y - SHOT_H));
            }
        }
        self.move_shot();
        if self.formation.frame(self.wave) {
            self.formation_erodes_shields();
            if self.formation.bottom().is_some_and(|b| b >= CANNON_Y) {
                self.game_over = true;
            }
        }
        self.move_bombs();
        if self.cannon_active() {
            self.drop_bomb(rng);
        }
        self.move_mystery(rng);
        if self.formation.count() == 0 {
            self.next_wave();
        }
        self.score - before
    }

    /// The shot rises pixel by pixel and stops at the first thing it meets.
    fn move_shot(&mut self) {
        let Some((x, mut y)) = self.shot else { return };
        for _ in 0..SHOT_SPEED {
            y -= 1;
            if Self::mystery_at(self.mystery, x, y) {
                self.mystery = None;
                self.mystery_timer = MYSTERY_GAP.start;
                self.score += MYSTERY_POINTS;
                self.shot = None;
                return;
            }
            if let Some((r, c)) = self.formation.invader_at(x, y) {
                self.formation.alive[r][c] = false;
                self.score += ROW_POINTS[r];
                self.shot = None;
                return;
            }
            if self.erode(x, y) || y < SHOT_TOP {
                self.shot = None;
                return;
            }
        }
        self.shot = Some((x, y));
    }

    fn formation_erodes_shields(&mut self) {
        let f = self.formation;
        if f.bottom().is_none_or(|b| b <= SHIELD_Y) {
            return;
        }
        for r in 0..ROWS {
            for c in 0..COLS {
                if !f.alive[r][c] {
                    continue;
                }
                let (x0, y0) = (f.col_x(c), f.row_y(r));
                for py in (y0..y0 + INVADER_H).step_by(SHIELD_BLOCK as usize) {
                    for px in (x0..x0 + INVADER_W).step_by(SHIELD_BLOCK as usize) {
                        self.erode(px, py);
                    }
                }
            }
        }
    }

    /// Bombs fall pixel by pixel: a shield block stops one (and is eroded), the cannon is hit.
    fn move_bombs(&mut self) {
        let speed = bomb_speed(self.wave);
        for i in 0..MAX_BOMBS {
            let Some((x, mut y)) = self.bombs[i] else { continue };
            let mut alive = true;
            for _ in 0..speed {
                y += 1;
                let tip = y + BOMB_H - 1;
                if self.erode(x, tip) | self.erode(x + 1, tip) {
                    alive = false;
                    break;
                }
                if self.cannon_active()
                    && x < self.cannon_x + CANNON_W
                    && x + BOMB_W > self.cannon_x
                    && tip >= CANNON_Y
                    && y < CANNON_Y + CANNON_H
                {
                    self.lose_life();
                    return;
                }
                if tip >= GROUND_Y {
                    alive = false;
                    break;
                }
            }
            self.bombs[i] = alive.then_some((x, y));
        }
    }

    fn lose_life(&mut self) {
        self.lives = self.lives.saturating_sub(1);
        self.bombs = [None; MAX_BOMBS];
        self.shot = None;
        self.cannon_x = CANNON_X0;
        self.respawn = RESPAWN_FRAMES;
        if self.lives == 0 {
            self.game_over = true;
        }
    }

    /// Half of the bombs come from the column nearest the cannon, the others from a random one.
    fn drop_bomb(&mut self, rng: &mut SeededRng) {
        let in_flight = self.bombs.iter().filter(|b| b.is_some()).count();
        if in_flight >= max_bombs(self.wave) || rng.random::<f32>() >= bomb_chance(self.wave) {
            return;
        }
        let cols: Vec<usize> = (0..COLS).filter(|&c| self.formation.lowest(c).is_some()).collect();
        if cols.is_empty() {
            return;
        }
        let aimed = rng.random::<bool>();
        let pick = rng.random_range(0..cols.len());
        let centre = self.cannon_x + CANNON_W / 2;
        let f = self.formation;
        let c = if aimed {
            *cols
                .iter()
                .min_by_key(|&&c| (f.col_x(c) + INVADER_W / 2 - centre).abs())
                .expect("cols is not empty")
        } else {
            cols[pick]
        };
        let r = f.lowest(c).expect("c has a living invader");
        let slot = self
            .bombs
            .iter()
            .position(|b| b.is_none())
            .expect("fewer than MAX_BOMBS in flight");
        self.bombs[slot] = Some((f.col_x(c) + INVADER_W / 2 - 1, f.row_y(r) + INVADER_H));
    }

    fn move_mystery(&mut self, rng: &mut SeededRng) {
        match self.mystery {
            Some((x, dir)) => {
                let x = x + dir;
                self.mystery = (x > -MYSTERY_W && x < WIDTH as i32).then_some((x, dir));
                if self.mystery.is_none() {
                    self.mystery_timer = rng.random_range(MYSTERY_GAP);
                }
            }
            None => {
                self.mystery_timer = self.mystery_timer.saturating_sub(1);
                if self.mystery_timer == 0 {
                    self.mystery = Some(if rng.random::<bool>() {
                        (-MYSTERY_W + 1, 1)
                    } else {
                        (WIDTH as i32 - 1, -1)
                    });
                }
            }
        }
    }

    fn next_wave(&mut self) {
        self.wave += 1;
        self.formation = Formation::new(self.wave);
        self.bombs = [None; MAX_BOMBS];
        self.shot = None;
        self.shields = [SHIELD_FULL; 3];
    }

    /// Where a shot fired from column `x` after `delay` more frames would end, and how many
    /// frames after it is fired (see [`Forecast::shot`]).
    pub fn predict_shot(&self, x: i32, delay: u32) -> (ShotEnd, u32) {
        self.forecast(delay as usize + FLIGHT_FRAMES).shot(self, x, delay)
    }

    /// The formation and the mystery ship over the next `frames` frames, as they go on without
    /// hits: what the expert aims with.
    pub fn forecast(&self, frames: usize) -> Forecast {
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
    pub fn shot_busy_frames(&self) -> u32 {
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
