//! The position-controlled gripper: a fitted model of the original's mocap weld and the arm behind it.
//!
//! In the original, a mocap body is set every step to the gripper's current pose plus
//! `0.05 m * a[0..3]`, and a soft weld (solref 0.02) pulls the gripper link towards it through
//! an arm whose joints are heavily damped. The observable result is a lagging response: a full
//! action moves the gripper about 0.032 m per step, not 0.05, motion stops within a step of
//! `a = 0`, and gravity makes the gripper sag a few millimetres over an episode.
//!
//! We do not simulate the arm. The grip site follows a second-order servo towards the step's
//! target, `x'' = K (target - x) - C x' + sag`, integrated at the physics substep with
//! semi-implicit Euler, and drives a kinematic rapier body that carries the fingers. `K`, `C` and
//! `sag` were fitted to the measured response (see `constants`). The table stops the gripper as
//! it stopped the original's (the fingertips rest on it at the height the original's Push setup
//! measured); the gripper is not slowed by the block, as the original's stiff weld barely is.

use super::constants::{
    FINGER_HALF, GRIP_TABLE_STOP, GRIPPER_DAMPING, GRIPPER_SAG, GRIPPER_STIFFNESS, SUBSTEP, TABLE_CENTRE, TABLE_HALF,
    TABLE_TOP,
};

/// State of the grip site: position and velocity in the world frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct GripperServo {
    /// Grip-site position, metres.
    pub pos: [f64; 3],
    /// Grip-site velocity, m/s.
    pub vel: [f64; 3],
}

impl GripperServo {
    /// A gripper at rest at `pos`.
    pub(crate) fn at_rest(pos: [f64; 3]) -> Self {
        GripperServo { pos, vel: [0.0; 3] }
    }

    /// Lowest height the grip site can reach at horizontal position `xy` with the fingers
    /// `opening` apart (sum of the two finger joint positions): over the table, the fingertips
    /// rest on it; elsewhere, on the floor.
    pub(crate) fn floor_at(xy: [f64; 2], opening: f64) -> f64 {
        let reach_x = FINGER_HALF[0];
        let reach_y =
            super::constants::FINGER_BODY_Y - super::constants::FINGER_GEOM_INSET + FINGER_HALF[1] + opening / 2.0;
        let over_table = (xy[0] - TABLE_CENTRE[0]).abs() < TABLE_HALF[0] + reach_x
            && (xy[1] - TABLE_CENTRE[1]).abs() < TABLE_HALF[1] + reach_y;
        if over_table {
            GRIP_TABLE_STOP
        } else {
            GRIP_TABLE_STOP - TABLE_TOP
        }
    }

    /// Advances one physics substep towards `target`.
    pub(crate) fn substep(&mut self, target: [f64; 3], opening: f64) {
        for k in 0..3 {
            let acc = GRIPPER_STIFFNESS * (target[k] - self.pos[k]) - GRIPPER_DAMPING * self.vel[k] + GRIPPER_SAG[k];
            self.vel[k] += acc * SUBSTEP;
            self.pos[k] += self.vel[k] * SUBSTEP;
        }
        let floor = Self::floor_at([self.pos[0], self.pos[1]], opening);
        if self.pos[2] < floor {
            // The contact is inelastic: the gripper stops on the surface.
            self.pos[2] = floor;
            self.vel[2] = self.vel[2].max(0.0);
        }
    }
}
