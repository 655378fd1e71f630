//! Built-in experts by environment name: the expert that `expert-eval --expert heuristic` and the
//! experiment configs use for each registered environment.

use il_core::Expert;

/// An expert built from the name of its environment.
pub type BoxedExpert = Box<dyn Expert + Send>;

/// One registered built-in expert.
pub struct ExpertEntry {
    /// The environment's registered name (see `il_envs::registry`).
    pub env: &'static str,
    /// One line saying what the expert does.
    pub summary: &'static str,
    /// Builds a fresh instance.
    pub make: fn() -> BoxedExpert,
}

/// The built-in expert of every registered environment.
pub const EXPERTS: &[ExpertEntry] = &[
    ExpertEntry {
        env: "point-mass",
        summary: "moves along the axis where the goal is farthest",
        make: || Box::new(crate::PointMassExpert::Discrete),
    },
    ExpertEntry {
        env: "point-mass-continuous",
        summary: "moves straight at the goal",
        make: || Box::new(crate::PointMassExpert::Continuous),
    },
    ExpertEntry {
        env: "lunar-lander",
        summary: "Gymnasium's LunarLander heuristic, discrete",
        make: || Box::new(crate::LunarLanderHeuristic::Discrete),
    },
    ExpertEntry {
        env: "lunar-lander-continuous",
        summary: "Gymnasium's LunarLander heuristic, continuous",
        make: || Box::new(crate::LunarLanderHeuristic::Continuous),
    },
    ExpertEntry {
        env: "fetch-reach",
        summary: "scripted: proportional control of the gripper towards the goal",
        make: || Box::new(crate::FetchExpert::new(il_envs::FetchTask::Reach)),
    },
    ExpertEntry {
        env: "fetch-push",
        summary: "scripted: behind the block on the goal line, lower, push",
        make: || Box::new(crate::FetchExpert::new(il_envs::FetchTask::Push)),
    },
    ExpertEntry {
        env: "fetch-pick-and-place",
        summary: "scripted: open above the block, descend, close, lift and carry",
        make: || Box::new(crate::FetchExpert::new(il_envs::FetchTask::PickAndPlace)),
    },
    ExpertEntry {
        env: "invaders",
        summary: "scripted, from the game state: dodges bombs, lines up under the best target, fires when a shot would hit",
        make: || Box::new(crate::InvadersExpert),
    },
    ExpertEntry {
        env: "invaders-state",
        summary: "the same scripted Invaders player",
        make: || Box::new(crate::InvadersExpert),
    },
];

/// No built-in expert for that environment.
#[derive(Debug, thiserror::Error)]
#[error("no built-in expert for environment `{env}`; environments with one: {known}")]
pub struct UnknownExpert {
    /// The environment asked for.
    pub env: String,
    /// The environments that have one, comma-separated.
    pub known: String,
}

/// Builds the built-in expert of environment `env`.
pub fn make_expert(env: &str) -> Result<BoxedExpert, UnknownExpert> {
    EXPERTS
        .iter()
        .find(|e| e.env == env)
        .map(|e| (e.make)())
        .ok_or_else(|| UnknownExpert {
            env: env.to_string(),
            known: EXPERTS.iter().map(|e| e.env).collect::<Vec<_>>().join(", "),
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_registered_env_has_an_expert() {
        for env in il_envs::registry::ENVS {
            assert!(make_expert(env.name).is_ok(), "no expert for {}", env.name);
        }
        assert!(make_expert("nope").is_err());
    }
}
