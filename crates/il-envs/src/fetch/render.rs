//! Fetch's `render`: two orthographic views side by side, from above (x to the right, y up) and
//! from the side (x to the right, z up): the table, the block, the goal with its 5 cm success
//! radius, and the gripper with its finger opening.

use il_core::Frame;

use super::FetchEnv;
use super::constants::{BLOCK_HALF, DISTANCE_THRESHOLD, TABLE_CENTRE, TABLE_HALF};
use crate::draw::{Canvas, Rgb};

/// Pixels per view side, and metres each view shows.
const VIEW: f64 = 320.0;
const SPAN: f64 = 0.8;
/// The lower corner (metres) of each view's window: x, and y (top view) or z (side view).
const X0: f64 = 0.9;
const Y0: f64 = 0.35;
const Z0: f64 = 0.3;

const BACKGROUND: Rgb = [235, 235, 235];
const TABLE: Rgb = [181, 140, 99];
const GOAL_ZONE: Rgb = [245, 180, 180];
const GOAL: Rgb = [200, 30, 30];
const BLOCK: Rgb = [60, 60, 60];
const GRIPPER: Rgb = [40, 90, 200];
const SEPARATOR: Rgb = [120, 120, 120];

/// A point of one view (metres along its two axes) in pixels of the frame.
fn px(view: usize, a: f64, b: f64, b0: f64) -> (f64, f64) {
    let scale = VIEW / SPAN;
    (view as f64 * VIEW + (a - X0) * scale, VIEW - (b - b0) * scale)
}

impl FetchEnv {
    /// The current state as two views (before the first reset, the gripper at its start).
    pub(super) fn frame(&self) -> Frame {
        let opening = self.finger_qpos()[0] + self.finger_qpos()[1];
        draw(self.grip_pos(), self.object_pos(), self.desired_goal(), opening)
    }
}

/// The two views of a gripper at `grip` with its fingers `opening` apart (beyond their closed
/// width), a block at `block` and the goal `goal`.
pub(crate) fn draw(grip: [f64; 3], block: Option<[f64; 3]>, goal: [f64; 3], opening: f64) -> Frame {
    let mut canvas = Canvas::new(2 * VIEW as usize, VIEW as usize, BACKGROUND);
    let m = VIEW / SPAN;
    let (tc, th) = (TABLE_CENTRE, TABLE_HALF);
    canvas.rect(
        px(0, tc[0] - th[0], tc[1] - th[1], Y0),
        px(0, tc[0] + th[0], tc[1] + th[1], Y0),
        TABLE,
    );
    canvas.rect(
        px(1, tc[0] - th[0], tc[2] - th[2], Z0),
        px(1, tc[0] + th[0], tc[2] + th[2], Z0),
        TABLE,
    );
    let views = [(0, 1, Y0), (1, 2, Z0)];
    for &(view, axis, b0) in &views {
        let at = |p: [f64; 3]| px(view, p[0], p[axis], b0);
        canvas.disc(at(goal), DISTANCE_THRESHOLD * m, GOAL_ZONE);
        canvas.disc(at(goal), 0.008 * m, GOAL);
        if let Some(block) = block {
            let (lo, hi) = (
                [block[0] - BLOCK_HALF, block[1] - BLOCK_HALF, block[2] - BLOCK_HALF],
                [block[0] + BLOCK_HALF, block[1] + BLOCK_HALF, block[2] + BLOCK_HALF],
            );
            canvas.rect(at(lo), at(hi), BLOCK);
        }
        // The fingers open along y: a bar across in the top view, a dot from the side.
        let opening = opening + 0.02;
        if view == 0 {
            let (a, b) = (
                [grip[0], grip[1] - opening / 2.0, grip[2]],
                [grip[0], grip[1] + opening / 2.0, grip[2]],
            );
            canvas.line(at(a), at(b), 0.01 * m, GRIPPER);
        }
        canvas.disc(at(grip), 0.012 * m, GRIPPER);
    }
    canvas.line((VIEW, 0.0), (VIEW, VIEW), 2.0, SEPARATOR);
    canvas.into_frame()
}
