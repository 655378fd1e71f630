//! Environments by name, for configs and command lines (`lunar-lander`, `fetch-push`, ...).

use il_core::Env;

/// An environment built from its registered name.
pub type BoxedEnv = Box<dyn Env + Send>;

/// One registered environment.
pub struct EnvEntry {
    /// The name used in configs and on the command line.
    pub name: &'static str,
    /// One line saying what it is.
    pub summary: &'static str,
    /// Builds a fresh instance.
    pub make: fn() -> BoxedEnv,
}

/// Every registered environment, in the order `--help` lists them.
pub const ENVS: &[EnvEntry] = &[
    EnvEntry {
        name: "point-mass",
        summary: "point in the unit square reaching a goal, 4 discrete actions",
        make: || Box::new(crate::PointMass::discrete()),
    },
    EnvEntry {
        name: "point-mass-continuous",
        summary: "point in the unit square reaching a goal, 2 continuous actions",
        make: || Box::new(crate::PointMass::continuous()),
    },
    EnvEntry {
        name: "lunar-lander",
        summary: "Gymnasium's LunarLander-v3 on rapier2d, 4 discrete actions",
        make: || Box::new(crate::LunarLander::discrete()),
    },
    EnvEntry {
        name: "lunar-lander-continuous",
        summary: "Gymnasium's LunarLander-v3 (continuous=True) on rapier2d, 2 continuous actions",
        make: || Box::new(crate::LunarLander::continuous()),
    },
    EnvEntry {
        name: "fetch-reach",
        summary: "Gymnasium-Robotics' FetchReach-v4 on rapier3d, 4 continuous actions",
        make: || Box::new(crate::FetchEnv::reach()),
    },
    EnvEntry {
        name: "fetch-push",
        summary: "Gymnasium-Robotics' FetchPush-v4 on rapier3d, 4 continuous actions",
        make: || Box::new(crate::FetchEnv::push()),
    },
    EnvEntry {
        name: "fetch-pick-and-place",
        summary: "Gymnasium-Robotics' FetchPickAndPlace-v4 on rapier3d, 4 continuous actions",
        make: || Box::new(crate::FetchEnv::pick_and_place()),
    },
    EnvEntry {
        name: "invaders",
        summary: "Space Invaders of our own from pixels: 4 x 84 x 84 stacked frames, 6 discrete actions",
        make: || Box::new(crate::Invaders::pixels()),
    },
    EnvEntry {
        name: "invaders-state",
        summary: "the same Invaders game with a compact feature-vector observation, 6 discrete actions",
        make: || Box::new(crate::Invaders::state_features()),
    },
];

/// The name was not registered.
#[derive(Debug, thiserror::Error)]
#[error("unknown environment `{name}`; known environments: {known}")]
pub struct UnknownEnv {
    /// The name asked for.
    pub name: String,
    /// The registered names, comma-separated.
    pub known: String,
}

/// Builds the environment registered as `name`.
pub fn make_env(name: &str) -> Result<BoxedEnv, UnknownEnv> {
    ENVS.iter()
        .find(|e| e.name == name)
        .map(|e| (e.make)())
        .ok_or_else(|| UnknownEnv {
            name: name.to_string(),
            known: ENVS.iter().map(|e| e.name).collect::<Vec<_>>().join(", "),
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_registered_env_resets() {
        for entry in ENVS {
            let mut env = make_env(entry.name).unwrap();
            let reset = env.reset(0).unwrap();
            env.observation_space().check_observation(&reset.obs).unwrap();
        }
    }

    #[test]
    fn unknown_names_list_the_known_ones() {
        let err = make_env("lunar-landr").err().unwrap().to_string();
        assert!(err.contains("`lunar-landr`") && err.contains("point-mass"), "{err}");
    }
}
