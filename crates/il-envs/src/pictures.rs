//! What a person labelling stored observations is shown (`cargo xtask human-expert`): a picture
//! of each observation, drawn from what it holds (queries come after the roll-out, from the pool,
//! not from the env's state), and the names of the actions.

use il_core::{Frame, Observation};

/// A picture of observation `obs` of task `task` (a registered name), or `None` for a task whose
/// observations cannot be drawn (Invaders' compact state) or an observation of the wrong size.
///
/// PointMass and Fetch observations hold every position drawn; LunarLander's lacks the terrain
/// (drawn flat at the helipad) and the legs' joint angles (drawn at rest); Invaders' pixels are
/// the newest of the four stacked frames, 4 times enlarged.
pub fn draw_observation(task: &str, obs: &Observation) -> Option<Frame> {
    let v = obs.to_vec();
    #[cfg(feature = "fetch")]
    let f = |i: usize| f64::from(v[i]);
    match (task, v.len()) {
        ("point-mass" | "point-mass-continuous", 4) => Some(crate::point_mass::draw([v[0], v[1]], [v[2], v[3]])),
        #[cfg(feature = "lunar-lander")]
        ("lunar-lander" | "lunar-lander-continuous", 8) => Some(crate::lunar_lander::draw_observation(&v)),
        // Reach: grip (3), fingers (2), velocities (5), then the goal (3).
        #[cfg(feature = "fetch")]
        ("fetch-reach", 13) => Some(crate::fetch::draw(
            [f(0), f(1), f(2)],
            None,
            [f(10), f(11), f(12)],
            f(3) + f(4),
        )),
        // Push, PickAndPlace: grip (3), block (3), relative (3), fingers (2), ..., then the goal (3).
        #[cfg(feature = "fetch")]
        ("fetch-push" | "fetch-pick-and-place", 28) => Some(crate::fetch::draw(
            [f(0), f(1), f(2)],
            Some([f(3), f(4), f(5)]),
            [f(25), f(26), f(27)],
            f(9) + f(10),
        )),
        #[cfg(feature = "invaders")]
        ("invaders", n) if n == 4 * 84 * 84 => {
            let last = &v[3 * 84 * 84..];
            let scale = 4;
            let side = 84 * scale;
            let mut rgb = Vec::with_capacity(side * side * 3);
            for y in 0..side {
                for x in 0..side {
                    // The learner sees the gray levels divided by 255.
                    let g = (last[(y / scale) * 84 + x / scale] * 255.0).round().clamp(0.0, 255.0) as u8;
                    rgb.extend_from_slice(&[g, g, g]);
                }
            }
            Some(Frame::new(side, side, rgb))
        }
        _ => None,
    }
}

/// The names of task `task`'s discrete actions, by index, or `None` (continuous actions, or an
/// unknown task).
pub fn action_names(task: &str) -> Option<&'static [&'static str]> {
    match task {
        "point-mass" => Some(&["+x", "-x", "+y", "-y"]),
        "lunar-lander" => Some(&["nothing", "left engine", "main engine", "right engine"]),
        #[cfg(feature = "invaders")]
        "invaders" | "invaders-state" => Some(&crate::invaders::ACTIONS),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use il_core::Env;

    use super::*;

    #[test]
    fn every_drawable_task_draws_its_reset_observation_and_others_say_none() {
        for task in crate::tasks() {
            let mut env = task.env();
            let reset = env.reset(3).unwrap();
            let picture = draw_observation(task.name(), &reset.obs);
            assert_eq!(picture.is_some(), task.name() != "invaders-state", "{}", task.name());
            if let Some(p) = picture {
                let colours: std::collections::BTreeSet<[u8; 3]> =
                    p.rgb().chunks(3).map(|c| [c[0], c[1], c[2]]).collect();
                assert!(colours.len() >= 2, "{}: a picture, not a blank", task.name());
            }
        }
        assert!(draw_observation("point-mass", &Observation::vector(vec![0.0; 3])).is_none());
        assert!(draw_observation("no-such-task", &Observation::vector(vec![0.0; 4])).is_none());
    }

    #[test]
    fn discrete_tasks_name_every_action() {
        for task in crate::tasks() {
            let n = task.env().action_space().discrete_n();
            let names = action_names(task.name());
            assert_eq!(names.map(<[&str]>::len), n, "{}", task.name());
        }
    }
}
