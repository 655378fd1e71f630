//! The Fetch observation: the original's layout, and its `mat2euler` angle convention.

use super::constants::DT;
use super::scene::BlockState;

/// Values in Reach's `observation` (without the goal).
pub(crate) const REACH_OBS: usize = 10;
/// Values in Push's and PickAndPlace's `observation` (without the goal).
pub(crate) const OBJECT_OBS: usize = 25;

/// Four times `f64::EPSILON`, the original's `_EPS4` cut-off.
const EPS4: f64 = 4.0 * f64::EPSILON;

/// Euler angles of a rotation matrix in the original's convention (`rotations.mat2euler`),
/// `m[row][col]`, returned as `[x, y, z]`.
pub(crate) fn mat2euler(m: &[[f64; 3]; 3]) -> [f64; 3] {
    let cy = (m[2][2] * m[2][2] + m[1][2] * m[1][2]).sqrt();
    if cy > EPS4 {
        [-m[1][2].atan2(m[2][2]), -(-m[0][2]).atan2(cy), -m[0][1].atan2(m[0][0])]
    } else {
        [0.0, -(-m[0][2]).atan2(cy), -(-m[1][0]).atan2(m[1][1])]
    }
}

/// The robot's part of the state: grip site and fingers.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct RobotState {
    /// Grip-site position, metres.
    pub grip_pos: [f64; 3],
    /// Grip-site velocity, m/s.
    pub grip_vel: [f64; 3],
    /// Finger joint positions `[right, left]`, metres.
    pub finger_q: [f64; 2],
    /// Finger joint velocities `[right, left]`, m/s.
    pub finger_qd: [f64; 2],
}

/// The original's `observation` vector: 10 values without a block, 25 with one.
pub(crate) fn observation(robot: &RobotState, block: Option<&BlockState>) -> Vec<f64> {
    let gv = robot.grip_vel.map(|v| v * DT);
    let fqd = robot.finger_qd.map(|v| v * DT);
    let mut out = Vec::with_capacity(OBJECT_OBS);
    out.extend(robot.grip_pos);
    match block {
        None => {
            out.extend(robot.finger_q);
            out.extend(gv);
            out.extend(fqd);
        }
        Some(b) => {
            out.extend(b.pos);
            out.extend((0..3).map(|k| b.pos[k] - robot.grip_pos[k]));
            out.extend(robot.finger_q);
            out.extend(mat2euler(&b.rot));
            out.extend((0..3).map(|k| b.linvel[k] * DT - gv[k]));
            out.extend(b.angvel.map(|w| w * DT));
            out.extend(gv);
            out.extend(fqd);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rot_z(t: f64) -> [[f64; 3]; 3] {
        [[t.cos(), -t.sin(), 0.0], [t.sin(), t.cos(), 0.0], [0.0, 0.0, 1.0]]
    }

    fn rot_x(t: f64) -> [[f64; 3]; 3] {
        [[1.0, 0.0, 0.0], [0.0, t.cos(), -t.sin()], [0.0, t.sin(), t.cos()]]
    }

    #[test]
    fn euler_angles_follow_the_original_convention() {
        let close = |a: [f64; 3], b: [f64; 3]| (0..3).all(|k| (a[k] - b[k]).abs() < 1e-12);
        assert!(close(mat2euler(&rot_z(0.0)), [0.0; 3]));
        assert!(
            close(mat2euler(&rot_z(0.3)), [0.0, 0.0, 0.3]),
            "{:?}",
            mat2euler(&rot_z(0.3))
        );
        assert!(
            close(mat2euler(&rot_x(-0.7)), [-0.7, 0.0, 0.0]),
            "{:?}",
            mat2euler(&rot_x(-0.7))
        );
        // Pitch of 90 degrees: the degenerate branch, x fixed at 0.
        let m = [[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]];
        let e = mat2euler(&m);
        assert_eq!(e[0], 0.0);
        assert!((e[1].abs() - std::f64::consts::FRAC_PI_2).abs() < 1e-12, "{e:?}");
    }

    #[test]
    fn layouts_have_the_original_sizes_and_order() {
        let robot = RobotState {
            grip_pos: [1.0, 2.0, 3.0],
            grip_vel: [1.0, 0.0, 0.0],
            finger_q: [0.01, 0.02],
            finger_qd: [0.5, 0.0],
        };
        let reach = observation(&robot, None);
        assert_eq!(reach.len(), REACH_OBS);
        assert_eq!(&reach[3..5], &[0.01, 0.02]);
        assert!((reach[5] - DT).abs() < 1e-15 && (reach[8] - 0.5 * DT).abs() < 1e-15);
        let block = BlockState {
            pos: [1.5, 2.0, 3.0],
            rot: rot_z(0.0),
            linvel: [0.0; 3],
            angvel: [0.0, 0.0, 2.0],
        };
        let push = observation(&robot, Some(&block));
        assert_eq!(push.len(), OBJECT_OBS);
        assert_eq!(&push[3..6], &[1.5, 2.0, 3.0]);
        assert_eq!(&push[6..9], &[0.5, 0.0, 0.0]);
        assert!((push[14] + DT).abs() < 1e-15, "relative velocity is block minus grip");
        assert!((push[19] - 2.0 * DT).abs() < 1e-15);
        assert!((push[20] - DT).abs() < 1e-15);
    }
}
