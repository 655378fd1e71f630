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
//! `sag` were fitted to the measured response (see `constants`).
//!
//! The fingertips' contact with the table (and, off the table, the floor) is part of the servo:
//! once they come within MuJoCo's 1 mm contact margin of the surface, it pushes the grip site
//! back with `n = max(0, k depth - c z')` and brakes its horizontal motion by `mu n` (Coulomb
//! friction: it can stop the gripper, never reverse it). `k`, `c` and `mu` were fitted by
//! `bench/fidelity/table_fit.py` to the original's probes: at rest the grip site sits at
//! z = 0.4195, pressing down with a full action sinks it to 0.4152 (original 0.4153), and
//! sliding while pressing down travels 0.011 m per step (original 0.012) instead of 0.032. The
//! gripper is not slowed by the block, as the original's stiff weld barely is.

use super::constants::{
    CONTACT_MARGIN, FINGER_BODY_Y, FINGER_GEOM_INSET, FINGER_HALF, FINGERTIP_BELOW_GRIP, GRIPPER_DAMPING, GRIPPER_SAG,
    GRIPPER_STIFFNESS, SUBSTEP, SURFACE_DAMPING, SURFACE_FRICTION, SURFACE_STIFFNESS, TABLE_CENTRE, TABLE_HALF,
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

    /// Grip-site height below which the surface under horizontal position `xy` pushes back, with
    /// the fingers `opening` apart (sum of the two finger joint positions): over the table, the
    /// fingertips within the contact margin of its top; elsewhere, of the floor.
    pub(crate) fn contact_height_at(xy: [f64; 2], opening: f64) -> f64 {
        let reach_x = FINGER_HALF[0];
        let reach_y = FINGER_BODY_Y - FINGER_GEOM_INSET + FINGER_HALF[1] + opening / 2.0;
        let over_table = (xy[0] - TABLE_CENTRE[0]).abs() < TABLE_HALF[0] + reach_x
            && (xy[1] - TABLE_CENTRE[1]).abs() < TABLE_HALF[1] + reach_y;
        let surface = if over_table { TABLE_TOP } else { 0.0 };
        surface + FINGERTIP_BELOW_GRIP + CONTACT_MARGIN
    }

    /// Advances one physics substep towards `target` (semi-implicit Euler).
    pub(crate) fn substep(&mut self, target: [f64; 3], opening: f64) {
        let mut acc = [0, 1, 2]
            .map(|k| GRIPPER_STIFFNESS * (target[k] - self.pos[k]) - GRIPPER_DAMPING * self.vel[k] + GRIPPER_SAG[k]);
        let depth = Self::contact_height_at([self.pos[0], self.pos[1]], opening) - self.pos[2];
        let normal = if depth > 0.0 {
            (SURFACE_STIFFNESS * depth - SURFACE_DAMPING * self.vel[2]).max(0.0)
        } else {
            0.0
        };
        acc[2] += normal;
        for (v, a) in self.vel.iter_mut().zip(acc) {
            *v += a * SUBSTEP;
        }
        let speed = self.vel[0].hypot(self.vel[1]);
        if speed > 0.0 {
            let keep = (speed - SURFACE_FRICTION * normal * SUBSTEP).max(0.0) / speed;
            self.vel[0] *= keep;
            self.vel[1] *= keep;
        }
        for (p, v) in self.pos.iter_mut().zip(self.vel) {
            *p += v * SUBSTEP;
        }
    }
}
