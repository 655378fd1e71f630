//! LunarLander's `render`: the 600 x 400 picture Gymnasium draws (black sky over white ground,
//! the lander and its legs in violet, the helipad's yellow flags), from the physical state.

use il_core::Frame;

use super::physics::LANDER_POLY;
use super::{CHUNKS, H, HELIPAD_X1, HELIPAD_X2, HELIPAD_Y, LEG_H, LEG_W, LunarLander, SCALE, VIEWPORT_H, VIEWPORT_W};
use crate::draw::{Canvas, Rgb};

const GROUND: Rgb = [255, 255, 255];
const SKY: Rgb = [0, 0, 0];
const BODY: Rgb = [128, 102, 230];
const LEG_IN_CONTACT: Rgb = [77, 200, 77];
const POLE: Rgb = [255, 255, 255];
const FLAG: Rgb = [204, 204, 0];

/// World metres to pixels, `y` from the top.
fn px(x: f64, y: f64) -> (f64, f64) {
    (x * SCALE, VIEWPORT_H - y * SCALE)
}

/// `points` (metres, relative to `origin`) turned by `angle` and placed at `origin`, in pixels.
fn placed(points: &[(f64, f64)], origin: [f32; 2], angle: f32) -> Vec<(f64, f64)> {
    let (s, c) = f64::from(angle).sin_cos();
    points
        .iter()
        .map(|&(x, y)| {
            px(
                f64::from(origin[0]) + c * x - s * y,
                f64::from(origin[1]) + s * x + c * y,
            )
        })
        .collect()
}

impl LunarLander {
    /// The current state as Gymnasium's `render` draws it; `None` before the first reset. A leg
    /// touching the ground is drawn green.
    pub(super) fn frame(&self) -> Option<Frame> {
        let (terrain, lander) = (self.terrain()?, self.lander_state()?);
        let mut canvas = Canvas::new(VIEWPORT_W as usize, VIEWPORT_H as usize, GROUND);
        for i in 0..CHUNKS - 1 {
            let (x1, y1, x2, y2) = (
                terrain.chunk_x[i],
                terrain.smooth_y[i],
                terrain.chunk_x[i + 1],
                terrain.smooth_y[i + 1],
            );
            canvas.polygon(&[px(x1, y1), px(x2, y2), px(x2, H), px(x1, H)], SKY);
        }
        let hull: Vec<(f64, f64)> = LANDER_POLY.iter().map(|&(x, y)| (x / SCALE, y / SCALE)).collect();
        canvas.polygon(&placed(&hull, lander.position, lander.angle), BODY);
        let (w, h) = (LEG_W / SCALE, LEG_H / SCALE);
        for leg in 0..2 {
            let colour = if lander.leg_contact[leg] { LEG_IN_CONTACT } else { BODY };
            let corners = [(-w, -h), (w, -h), (w, h), (-w, h)];
            canvas.polygon(
                &placed(&corners, lander.leg_positions[leg], lander.leg_angles[leg]),
                colour,
            );
        }
        helipad_flags(&mut canvas);
        Some(canvas.into_frame())
    }
}

/// A picture of a LunarLander observation (8 values): the lander where the observation puts it,
/// over flat ground at the helipad's height (the terrain is not in the observation), its legs at
/// their rest splay, green where the observation says they touch.
pub(crate) fn draw_observation(obs: &[f32]) -> Frame {
    let x = f64::from(obs[0]) * (VIEWPORT_W / SCALE / 2.0) + VIEWPORT_W / SCALE / 2.0;
    let y = f64::from(obs[1]) * (H / 2.0) + HELIPAD_Y + super::LEG_DOWN / SCALE;
    let angle = obs[4];
    let mut canvas = Canvas::new(VIEWPORT_W as usize, VIEWPORT_H as usize, GROUND);
    canvas.polygon(
        &[
            px(0.0, HELIPAD_Y),
            px(VIEWPORT_W / SCALE, HELIPAD_Y),
            px(VIEWPORT_W / SCALE, H),
            px(0.0, H),
        ],
        SKY,
    );
    let origin = [x as f32, y as f32];
    let hull: Vec<(f64, f64)> = LANDER_POLY.iter().map(|&(x, y)| (x / SCALE, y / SCALE)).collect();
    canvas.polygon(&placed(&hull, origin, angle), BODY);
    let (w, h) = (LEG_W / SCALE, LEG_H / SCALE);
    for (leg, side) in [(0usize, 1.0f64), (1, -1.0)] {
        let colour = if obs[6 + leg] > 0.5 { LEG_IN_CONTACT } else { BODY };
        let (s, c) = f64::from(angle).sin_cos();
        let (ox, oy) = (side * super::LEG_AWAY / SCALE, -super::LEG_DOWN / SCALE);
        let at = [(x + c * ox - s * oy) as f32, (y + s * ox + c * oy) as f32];
        let corners = [(-w, -h), (w, -h), (w, h), (-w, h)];
        canvas.polygon(&placed(&corners, at, angle + (side * 0.5) as f32), colour);
    }
    helipad_flags(&mut canvas);
    canvas.into_frame()
}

/// The helipad's two flags: a white pole and a yellow pennant each.
fn helipad_flags(canvas: &mut Canvas) {
    for x in [HELIPAD_X1, HELIPAD_X2] {
        let (bottom, top) = (HELIPAD_Y, HELIPAD_Y + 50.0 / SCALE);
        canvas.line(px(x, bottom), px(x, top), 1.0, POLE);
        canvas.polygon(
            &[
                px(x, top),
                px(x, top - 10.0 / SCALE),
                px(x + 25.0 / SCALE, top - 5.0 / SCALE),
            ],
            FLAG,
        );
    }
}
