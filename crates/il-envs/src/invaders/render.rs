//! Drawing the game state into a native 210 × 160 grayscale frame, Atari style.
//!
//! Each kind of object has its own gray level, so a frame is also a colour-indexed
//! image: [`colour`] maps a level back to a display colour for the render command.

use super::game::{
    BOMB_H, BOMB_W, CANNON_H, CANNON_W, CANNON_Y, COLS, GROUND_Y, HEIGHT, INVADER_H, InvadersState, MYSTERY_H,
    MYSTERY_Y, ROWS, SHIELD_BLOCK, SHIELD_COLS, SHIELD_ROWS, SHIELD_XS, SHIELD_Y, SHOT_H, WIDTH,
};

/// Gray level of the background.
pub(crate) const BACKGROUND: u8 = 0;
/// Gray level of the ground line.
pub(crate) const GROUND: u8 = 90;
/// Gray level of the shields.
pub(crate) const SHIELD: u8 = 110;
/// Gray level of the cannon.
pub(crate) const CANNON: u8 = 140;
/// Gray level of the score and lives digits.
pub(crate) const DIGITS: u8 = 150;
/// Gray level of the mystery ship.
pub(crate) const MYSTERY: u8 = 170;
/// Gray level of the invaders of each row, top row first.
pub(crate) const INVADER: [u8; ROWS] = [230, 230, 200, 200, 180, 180];
/// Gray level of the bombs.
pub(crate) const BOMB: u8 = 215;
/// Gray level of the player's shot.
pub(crate) const SHOT: u8 = 255;

/// Display colour of a gray level drawn by [`draw`] (other levels stay gray).
pub(crate) fn colour(level: u8) -> [u8; 3] {
    match level {
        BACKGROUND => [0, 0, 0],
        GROUND => [80, 160, 60],
        SHIELD => [180, 120, 40],
        CANNON => [60, 200, 80],
        DIGITS => [200, 200, 90],
        MYSTERY => [220, 60, 200],
        180 => [120, 200, 240],
        200 => [200, 220, 90],
        BOMB => [240, 240, 240],
        230 => [230, 150, 60],
        SHOT => [255, 255, 255],
        g => [g, g, g],
    }
}

/// Invader sprites by kind (rows 0-1, 2-3, 4-5) and pose, 8 rows of 8 pixels (bit 7 leftmost).
const INVADER_SPRITES: [[[u8; 8]; 2]; 3] = [
    [
        [0x18, 0x3c, 0x7e, 0xdb, 0xff, 0x24, 0x5a, 0xa5],
        [0x18, 0x3c, 0x7e, 0xdb, 0xff, 0x5a, 0x81, 0x42],
    ],
    [
        [0x24, 0xbd, 0xdb, 0xff, 0xff, 0x7e, 0x24, 0x42],
        [0x24, 0x3c, 0x5a, 0xff, 0xff, 0xbd, 0xa5, 0x24],
    ],
    [
        [0x3c, 0x7e, 0xff, 0xdb, 0xff, 0x24, 0x5a, 0xc3],
        [0x3c, 0x7e, 0xff, 0xdb, 0xff, 0x66, 0xdb, 0x24],
    ],
];
/// The cannon, 8 rows of 7 pixels (bit 6 leftmost).
const CANNON_SPRITE: [u8; 8] = [0x08, 0x1c, 0x1c, 0x7f, 0x7f, 0x7f, 0x7f, 0x7f];
/// The mystery ship, 7 rows of 16 pixels (bit 15 leftmost).
const MYSTERY_SPRITE: [u16; 7] = [0x07e0, 0x1ff8, 0x3ffc, 0x6db6, 0xffff, 0x399c, 0x1008];
/// Digits 0-9 in a 3 × 5 font, 5 rows of 3 bits (bit 2 leftmost).
const FONT: [[u8; 5]; 10] = [
    [7, 5, 5, 5, 7],
    [2, 6, 2, 2, 7],
    [7, 1, 7, 4, 7],
    [7, 1, 3, 1, 7],
    [5, 5, 7, 1, 1],
    [7, 4, 7, 1, 7],
    [7, 4, 7, 5, 7],
    [7, 1, 1, 2, 2],
    [7, 5, 7, 5, 7],
    [7, 5, 7, 1, 7],
];

/// Sets pixel `(x, y)` if it lies on the frame.
fn put(out: &mut [u8], x: i32, y: i32, level: u8) {
    if (0..WIDTH as i32).contains(&x) && (0..HEIGHT as i32).contains(&y) {
        out[y as usize * WIDTH + x as usize] = level;
    }
}

/// Draws the set bits of a sprite (`width` bits per row, most significant leftmost).
fn sprite(out: &mut [u8], rows: impl IntoIterator<Item = u32>, width: i32, x: i32, y: i32, level: u8) {
    for (dy, bits) in rows.into_iter().enumerate() {
        for dx in 0..width {
            if bits >> (width - 1 - dx) & 1 == 1 {
                put(out, x + dx, y + dy as i32, level);
            }
        }
    }
}

/// Fills a rectangle.
fn rect(out: &mut [u8], x: i32, y: i32, w: i32, h: i32, level: u8) {
    for yy in y..y + h {
        for xx in x..x + w {
            put(out, xx, yy, level);
        }
    }
}

/// Draws `n` in the 3 × 5 font scaled ×2, right-aligned so that its last digit ends at `right`.
fn number(out: &mut [u8], mut n: u32, right: i32, y: i32) {
    let mut x = right - 6;
    loop {
        for (dy, bits) in FONT[(n % 10) as usize].iter().enumerate() {
            for dx in 0..3 {
                if bits >> (2 - dx) & 1 == 1 {
                    rect(out, x + 2 * dx, y + 2 * dy as i32, 2, 2, DIGITS);
                }
            }
        }
        n /= 10;
        if n == 0 {
            break;
        }
        x -= 8;
    }
}

/// Draws `state` into `out` (`HEIGHT * WIDTH` bytes, row-major). Bombs flicker: they are drawn
/// on even frames only, as the Atari draws some objects on alternate frames, which is why the
/// observation is the max of the last two frames.
pub(crate) fn draw(state: &InvadersState, out: &mut [u8]) {
    assert_eq!(out.len(), WIDTH * HEIGHT, "render::draw needs a 210 x 160 buffer");
    out.fill(BACKGROUND);
    number(out, state.score, 56, 1);
    number(out, state.lives, 152, 1);
    if let Some((mx, _)) = state.mystery {
        sprite(out, MYSTERY_SPRITE.map(u32::from), 16, mx, MYSTERY_Y, MYSTERY);
        debug_assert_eq!(MYSTERY_SPRITE.len() as i32, MYSTERY_H);
    }
    let f = &state.formation;
    for r in 0..ROWS {
        let kind = &INVADER_SPRITES[r / 2][usize::from(f.pose)];
        for c in 0..COLS {
            if f.alive[r][c] {
                sprite(out, kind.map(u32::from), 8, f.col_x(c), f.row_y(r), INVADER[r]);
            }
        }
    }
    debug_assert_eq!(INVADER_SPRITES[0][0].len() as i32, INVADER_H);
    for (s, &sx) in SHIELD_XS.iter().enumerate() {
        for bit in 0..SHIELD_ROWS * SHIELD_COLS {
            if state.shields[s] >> bit & 1 == 1 {
                let (r, c) = ((bit / SHIELD_COLS) as i32, (bit % SHIELD_COLS) as i32);
                rect(
                    out,
                    sx + c * SHIELD_BLOCK,
                    SHIELD_Y + r * SHIELD_BLOCK,
                    SHIELD_BLOCK,
                    SHIELD_BLOCK,
                    SHIELD,
                );
            }
        }
    }
    if state.respawn == 0 {
        sprite(
            out,
            CANNON_SPRITE.map(u32::from),
            CANNON_W,
            state.cannon_x,
            CANNON_Y,
            CANNON,
        );
        debug_assert_eq!(CANNON_SPRITE.len() as i32, CANNON_H);
    }
    if let Some((x, y)) = state.shot {
        rect(out, x, y, 1, SHOT_H, SHOT);
    }
    if state.frame.is_multiple_of(2) {
        for &(x, y) in state.bombs.iter().flatten() {
            rect(out, x, y, BOMB_W, BOMB_H, BOMB);
        }
    }
    rect(out, 0, GROUND_Y, WIDTH as i32, 1, GROUND);
}
