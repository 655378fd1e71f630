//! The rules of Invaders, one 60 Hz frame at a time, on the privileged game state.
//!
//! Coordinates are native pixels of the 160 × 210 playfield, x to the right and y downwards.
//! Everything that decides the game lives in [`InvadersState`]; the only randomness (bomb drops,
//! the mystery ship) comes from the RNG passed to `InvadersState::tick`, so the state alone is
//! what the expert needs and what `expert_obs` encodes. The formation is in `formation`, the
//! look-ahead of shots in `forecast`, the `expert_obs` encoding in `expert_obs`.

use il_core::SeededRng;
use il_core::rand::RngExt;

use super::formation::Formation;

/// Playfield width, native pixels.
pub(crate) const WIDTH: usize = 160;
/// Playfield height, native pixels.
pub(crate) const HEIGHT: usize = 210;
/// Rows of the formation.
pub(crate) const ROWS: usize = 6;
/// Columns of the formation.
pub(crate) const COLS: usize = 6;
/// Points of an invader by row, top row first (bottom to top: 5, 10, 15, 20, 25, 30).
pub(crate) const ROW_POINTS: [u32; ROWS] = [30, 25, 20, 15, 10, 5];
/// Invader bounding box width.
pub(crate) const INVADER_W: i32 = 8;
/// Invader bounding box height.
pub(crate) const INVADER_H: i32 = 8;
/// Horizontal distance between the left edges of neighbouring columns.
pub(crate) const COL_SPACING: i32 = 16;
/// Vertical distance between the top edges of neighbouring rows.
pub(crate) const ROW_SPACING: i32 = 14;
/// The formation's left edge at the start of a wave.
pub(crate) const FORMATION_X0: i32 = 24;
/// The top row's y at the start of the first wave.
pub(crate) const FORMATION_Y0: i32 = 31;
/// How much lower each later wave starts (up to [`WAVE_DROP_MAX`] waves).
pub(crate) const WAVE_DROP: i32 = 8;
/// Waves after which the start height stops dropping.
pub(crate) const WAVE_DROP_MAX: i32 = 4;
/// Leftmost pixel an invader or the cannon may occupy.
pub(crate) const FIELD_LEFT: i32 = 8;
/// One past the rightmost pixel an invader or the cannon may occupy.
pub(crate) const FIELD_RIGHT: i32 = 152;
/// Sideways step of one march.
pub(crate) const MARCH_DX: i32 = 2;
/// Step down at an edge.
pub(crate) const MARCH_DY: i32 = 8;
/// The cannon's top row.
pub(crate) const CANNON_Y: i32 = 185;
/// Cannon width.
pub(crate) const CANNON_W: i32 = 7;
/// Cannon height.
pub(crate) const CANNON_H: i32 = 8;
/// The cannon's left edge at the start and after a lost life.
pub(crate) const CANNON_X0: i32 = 36;
/// Smallest cannon x (left edge).
pub(crate) const CANNON_MIN: i32 = FIELD_LEFT;
/// Largest cannon x (left edge).
pub(crate) const CANNON_MAX: i32 = FIELD_RIGHT - CANNON_W;
/// The ground line's row.
pub(crate) const GROUND_Y: i32 = 195;
/// Height of the player's shot (1 pixel wide).
pub(crate) const SHOT_H: i32 = 4;
/// Pixels the player's shot rises per frame.
pub(crate) const SHOT_SPEED: i32 = 4;
/// Shots above this row leave the playfield (the score is drawn above it).
pub(crate) const SHOT_TOP: i32 = 12;
/// Bomb width.
pub(crate) const BOMB_W: i32 = 2;
/// Bomb height.
pub(crate) const BOMB_H: i32 = 4;
/// Most bombs in flight at once, over all waves (the size of the bomb array).
pub(crate) const MAX_BOMBS: usize = 6;
/// Left edges of the three shields.
pub(crate) const SHIELD_XS: [i32; 3] = [28, 72, 116];
/// The shields' top row.
pub(crate) const SHIELD_Y: i32 = 157;
/// Side of one shield block, pixels.
pub(crate) const SHIELD_BLOCK: i32 = 2;
/// Blocks across a shield.
pub(crate) const SHIELD_COLS: usize = 8;
/// Blocks down a shield.
pub(crate) const SHIELD_ROWS: usize = 6;
/// Shield width, pixels.
pub(crate) const SHIELD_W: i32 = SHIELD_COLS as i32 * SHIELD_BLOCK;
/// Shield height, pixels.
pub(crate) const SHIELD_H: i32 = SHIELD_ROWS as i32 * SHIELD_BLOCK;
/// The mystery ship's top row.
pub(crate) const MYSTERY_Y: i32 = 14;
/// Mystery ship width.
pub(crate) const MYSTERY_W: i32 = 16;
/// Mystery ship height.
pub(crate) const MYSTERY_H: i32 = 7;
/// Points for the mystery ship.
pub(crate) const MYSTERY_POINTS: u32 = 200;
/// Frames between two mystery ships: drawn uniformly from this range.
pub(crate) const MYSTERY_GAP: std::ops::Range<u32> = 600..1200;
/// Lives at the start.
pub(crate) const LIVES: u32 = 3;
/// Frames the cannon is away after a hit (no input, no hits, no new bombs).
pub(crate) const RESPAWN_FRAMES: u32 = 64;

/// The intact shape of a shield: blocks row by row, bit `r * 8 + c`; rounded top corners and an
/// arch in the bottom middle.
pub(crate) const SHIELD_FULL: u64 = {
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

/// Most bombs in flight at once in `wave`.
pub(crate) fn max_bombs(wave: u32) -> usize {
    (3 + wave.saturating_sub(1) as usize / 2).min(MAX_BOMBS)
}

/// Pixels a bomb falls per frame in `wave`.
pub(crate) fn bomb_speed(wave: u32) -> i32 {
    (2 + wave.saturating_sub(1) as i32 / 3).min(4)
}

/// Chance per frame that a bomb is dropped (when fewer than [`max_bombs`] are in flight).
pub(crate) fn bomb_chance(wave: u32) -> f32 {
    (0.03 + 0.01 * wave.saturating_sub(1) as f32).min(0.12)
}

/// The input of one frame: a sideways move and the fire button.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Input {
    /// -1 left, 0 stay, +1 right.
    pub dx: i32,
    /// The fire button is held.
    pub fire: bool,
}

impl Input {
    /// The input of Atari action `a` (NOOP, FIRE, RIGHT, LEFT, RIGHTFIRE, LEFTFIRE).
    pub(crate) fn from_action(a: usize) -> Self {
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
    /// The shields' intact blocks, bit `r * 8 + c` (all intact: see `SHIELD_FULL`).
    pub shields: [u64; 3],
}

impl InvadersState {
    /// The state at the start of a game; `mystery_timer` comes from the episode's RNG.
    pub(crate) fn new(mystery_timer: u32) -> Self {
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
    pub(crate) fn shield_block(px: i32, py: i32) -> Option<(usize, u32)> {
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
    pub(crate) fn shield_at(&self, px: i32, py: i32) -> bool {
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
    pub(crate) fn mystery_at(mystery: Option<(i32, i32)>, px: i32, py: i32) -> bool {
        mystery.is_some_and(|(mx, _)| {
            (mx..mx + MYSTERY_W).contains(&px) && (MYSTERY_Y..MYSTERY_Y + MYSTERY_H).contains(&py)
        })
    }

    /// The cannon is in play (not away after a hit, game not over).
    pub fn cannon_active(&self) -> bool {
        self.respawn == 0 && !self.game_over
    }

    /// Plays one frame with `input`; returns the points scored in it.
    pub(crate) fn tick(&mut self, input: Input, rng: &mut SeededRng) -> u32 {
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

    /// Bombs fall pixel by pixel (see [`BombPixel`]): a shield block stops one (and is eroded),
    /// the cannon is hit, the ground stops it.
    fn move_bombs(&mut self) {
        let speed = bomb_speed(self.wave);
        for i in 0..MAX_BOMBS {
            let Some((x, mut y)) = self.bombs[i] else { continue };
            let mut alive = true;
            for _ in 0..speed {
                y += 1;
                let pixel = self.bomb_pixel(x, y);
                if pixel.on_shield() {
                    let tip = y + BOMB_H - 1;
                    self.erode(x, tip);
                    self.erode(x + 1, tip);
                    alive = false;
                    break;
                }
                if self.cannon_active() && pixel.in_cannon_rows && bomb_overlaps_cannon(x, self.cannon_x, 0) {
                    self.lose_life();
                    return;
                }
                if pixel.on_ground {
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
}

/// What a bomb in column `x` meets when it has fallen to top row `y`, one pixel of its fall:
/// the one description of falling bombs, which the game plays in `move_bombs` and the expert's
/// look-ahead forecasts (on the shields as they are).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct BombPixel {
    /// The tip of either of the bomb's two columns lies on an intact shield block.
    shield: [bool; 2],
    /// The bomb overlaps the rows of the cannon.
    pub(crate) in_cannon_rows: bool,
    /// The tip has reached the ground line.
    pub(crate) on_ground: bool,
}

impl BombPixel {
    /// A shield stops the bomb here (and loses the blocks under its tip).
    pub(crate) fn on_shield(&self) -> bool {
        self.shield[0] || self.shield[1]
    }
}

/// Whether a bomb in column `x` overlaps, across, a cannon whose left edge is `cannon_x`,
/// widened by `margin` pixels on each side (the game: 0).
pub(crate) fn bomb_overlaps_cannon(x: i32, cannon_x: i32, margin: i32) -> bool {
    x < cannon_x + CANNON_W + margin && x + BOMB_W > cannon_x - margin
}

impl InvadersState {
    /// What a bomb in column `x` meets at top row `y` (see [`BombPixel`]).
    pub(crate) fn bomb_pixel(&self, x: i32, y: i32) -> BombPixel {
        let tip = y + BOMB_H - 1;
        BombPixel {
            shield: [self.shield_at(x, tip), self.shield_at(x + 1, tip)],
            in_cannon_rows: tip >= CANNON_Y && y < CANNON_Y + CANNON_H,
            on_ground: tip >= GROUND_Y,
        }
    }
}
