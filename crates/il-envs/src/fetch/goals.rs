//! Block and goal sampling, in the original's ranges, rejection rule and draw order.

use il_core::SeededRng;
use il_core::rand::RngExt;

use super::constants::{
    HEIGHT_OFFSET, OBJ_MIN_DISTANCE, OBJ_RANGE, TARGET_AIR_MAX, TARGET_AIR_PROBABILITY, TARGET_RANGE,
};

/// Where an episode starts and what it must reach.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Episode {
    /// The block's starting centre (xy), if the task has a block.
    pub block_xy: Option<[f64; 2]>,
    /// The goal.
    pub goal: [f64; 3],
}

/// Draws an episode as the original does: the block first (redrawn while closer than 0.1 m to
/// the gripper in xy), then the goal box, then for PickAndPlace whether and how high the goal
/// is in the air.
pub(crate) fn sample(rng: &mut SeededRng, init_grip: [f64; 3], has_object: bool, target_in_the_air: bool) -> Episode {
    let block_xy = has_object.then(|| {
        loop {
            let xy = [0, 1].map(|k| init_grip[k] + rng.random_range(-OBJ_RANGE..OBJ_RANGE));
            if (xy[0] - init_grip[0]).hypot(xy[1] - init_grip[1]) >= OBJ_MIN_DISTANCE {
                break xy;
            }
        }
    });
    let mut goal = [0, 1, 2].map(|k| init_grip[k] + rng.random_range(-TARGET_RANGE..TARGET_RANGE));
    if has_object {
        goal[2] = HEIGHT_OFFSET;
        if target_in_the_air && rng.random_range(0.0..1.0) < TARGET_AIR_PROBABILITY {
            goal[2] += rng.random_range(0.0..TARGET_AIR_MAX);
        }
    }
    Episode { block_xy, goal }
}
