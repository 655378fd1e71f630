//! The task registry: every environment by name, with its built-in expert, for configs and command lines.

use il_core::{Env, Expert};

/// An environment built by a [`Task`].
pub type BoxedEnv = Box<dyn Env + Send>;
/// A built-in expert built by a [`Task`].
pub type BoxedExpert = Box<dyn Expert + Send>;

/// How a compiled-in task builds its env and its expert.
#[derive(Clone, Copy)]
struct Makers {
    env: fn() -> BoxedEnv,
    expert: fn() -> BoxedExpert,
}

/// One registered task: an environment and the built-in expert that labels it.
pub struct Task {
    name: &'static str,
    /// See [`Task::revision`].
    revision: u32,
    summary: &'static str,
    expert_summary: &'static str,
    /// The cargo feature of the env family; `None`: always compiled.
    feature: Option<&'static str>,
    /// `None` when the feature is off.
    makers: Option<Makers>,
}

impl std::fmt::Debug for Task {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Task").field("name", &self.name).finish_non_exhaustive()
    }
}

impl Task {
    /// The name used in configs and on the command line (`point-mass`, `fetch-push`, ...).
    pub fn name(&self) -> &'static str {
        self.name
    }

    /// The revision of the env and its built-in expert: raised whenever a change to either
    /// changes what they do for a seed (the golden hashes of `golden.rs` change with it). Run
    /// folders record it, so records of an older revision are never taken for this one's.
    pub fn revision(&self) -> u32 {
        self.revision
    }

    /// One line saying what the environment is.
    pub fn summary(&self) -> &'static str {
        self.summary
    }

    /// One line saying what the built-in expert does.
    pub fn expert_summary(&self) -> &'static str {
        self.expert_summary
    }

    /// A fresh environment (reset it before stepping).
    pub fn env(&self) -> BoxedEnv {
        (self.compiled().env)()
    }

    /// A fresh built-in expert.
    pub fn expert(&self) -> BoxedExpert {
        (self.compiled().expert)()
    }

    fn compiled(&self) -> Makers {
        // `task` and `tasks` hand out compiled-in tasks only.
        self.makers.expect("only compiled-in tasks are handed out")
    }
}

/// Makers of a task in family `$feature`, or `None` when that feature is off.
macro_rules! makers {
    ($feature:literal, $env:expr, $expert:expr) => {{
        #[cfg(feature = $feature)]
        const MAKERS: Option<Makers> = Some(Makers {
            env: || -> BoxedEnv { Box::new($env) },
            expert: || -> BoxedExpert { Box::new($expert) },
        });
        #[cfg(not(feature = $feature))]
        const MAKERS: Option<Makers> = None;
        MAKERS
    }};
}

/// Every task, compiled in or not, in the order `--help` lists them.
static TASKS: [Task; 9] = [
    Task {
        name: "point-mass",
        revision: 1,
        summary: "point in the unit square reaching a goal, 4 discrete actions",
        expert_summary: "moves along the axis where the goal is farthest",
        feature: None,
        makers: Some(Makers {
            env: || Box::new(crate::PointMass::discrete()),
            expert: || Box::new(crate::PointMassExpert::Discrete),
        }),
    },
    Task {
        name: "point-mass-continuous",
        revision: 1,
        summary: "point in the unit square reaching a goal, 2 continuous actions",
        expert_summary: "moves straight at the goal",
        feature: None,
        makers: Some(Makers {
            env: || Box::new(crate::PointMass::continuous()),
            expert: || Box::new(crate::PointMassExpert::Continuous),
        }),
    },
    Task {
        name: "lunar-lander",
        revision: 3,
        summary: "Gymnasium's LunarLander-v3 on a Box2D-style solver, 4 discrete actions",
        expert_summary: "Gymnasium's LunarLander heuristic, discrete",
        feature: Some("lunar-lander"),
        makers: makers!(
            "lunar-lander",
            crate::LunarLander::discrete(),
            crate::LunarLanderHeuristic::Discrete
        ),
    },
    Task {
        name: "lunar-lander-continuous",
        revision: 3,
        summary: "Gymnasium's LunarLander-v3 (continuous=True) on a Box2D-style solver, 2 continuous actions",
        expert_summary: "Gymnasium's LunarLander heuristic, continuous",
        feature: Some("lunar-lander"),
        makers: makers!(
            "lunar-lander",
            crate::LunarLander::continuous(),
            crate::LunarLanderHeuristic::Continuous
        ),
    },
    Task {
        name: "fetch-reach",
        revision: 2,
        summary: "Gymnasium-Robotics' FetchReach-v4 on rapier3d, 4 continuous actions",
        expert_summary: "scripted: proportional control of the gripper towards the goal",
        feature: Some("fetch"),
        makers: makers!(
            "fetch",
            crate::FetchEnv::reach(),
            crate::FetchExpert::new(crate::FetchTask::Reach)
        ),
    },
    Task {
        name: "fetch-push",
        revision: 2,
        summary: "Gymnasium-Robotics' FetchPush-v4 on rapier3d, 4 continuous actions",
        expert_summary: "scripted: behind the block on the goal line, lower, push",
        feature: Some("fetch"),
        makers: makers!(
            "fetch",
            crate::FetchEnv::push(),
            crate::FetchExpert::new(crate::FetchTask::Push)
        ),
    },
    Task {
        name: "fetch-pick-and-place",
        revision: 2,
        summary: "Gymnasium-Robotics' FetchPickAndPlace-v4 on rapier3d, 4 continuous actions",
        expert_summary: "scripted: open above the block, descend, close, lift and carry",
        feature: Some("fetch"),
        makers: makers!(
            "fetch",
            crate::FetchEnv::pick_and_place(),
            crate::FetchExpert::new(crate::FetchTask::PickAndPlace)
        ),
    },
    Task {
        name: "invaders",
        revision: 1,
        summary: "Space Invaders of our own from pixels: 4 x 84 x 84 stacked frames, 6 discrete actions",
        expert_summary: "scripted, from the game state: dodges bombs, lines up under the best target, fires when a shot would hit",
        feature: Some("invaders"),
        makers: makers!("invaders", crate::Invaders::pixels(), crate::InvadersExpert),
    },
    Task {
        name: "invaders-state",
        // 2: 74 features measured from the cannon, with the game's look-ahead (were 55).
        revision: 2,
        summary: "the same Invaders game with a compact feature-vector observation (74 values, positions from the cannon, the game's look-ahead of bombs and shot), 6 discrete actions",
        expert_summary: "the same scripted Invaders player",
        feature: Some("invaders"),
        makers: makers!("invaders", crate::Invaders::state_features(), crate::InvadersExpert),
    },
];

/// No compiled-in task has that name.
#[derive(Debug, thiserror::Error)]
pub enum UnknownTask {
    /// No task of that name exists.
    #[error("unknown environment `{name}`; known environments: {known}")]
    Unknown {
        /// The name asked for.
        name: String,
        /// The compiled-in names, comma-separated.
        known: String,
    },
    /// The task exists, but its env family's cargo feature is off.
    #[error("environment `{name}` is not compiled in: enable the il-envs cargo feature `{feature}`")]
    CompiledOut {
        /// The name asked for.
        name: String,
        /// The il-envs cargo feature that compiles it in.
        feature: &'static str,
    },
}

/// The task registered as `name`.
pub fn task(name: &str) -> Result<&'static Task, UnknownTask> {
    match TASKS.iter().find(|t| t.name == name) {
        Some(t) if t.makers.is_some() => Ok(t),
        Some(t) => Err(UnknownTask::CompiledOut {
            name: name.to_string(),
            feature: t.feature.expect("tasks without a feature are always compiled"),
        }),
        None => Err(UnknownTask::Unknown {
            name: name.to_string(),
            known: tasks().map(Task::name).collect::<Vec<_>>().join(", "),
        }),
    }
}

/// The compiled-in tasks, in the order `--help` lists them.
pub fn tasks() -> impl Iterator<Item = &'static Task> {
    TASKS.iter().filter(|t| t.makers.is_some())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_task_resets_and_its_expert_labels_the_first_state() {
        for t in tasks() {
            let mut env = t.env();
            let reset = env.reset(0).unwrap();
            env.observation_space().check_observation(&reset.obs).unwrap();
            let action = t
                .expert()
                .label(il_core::Query {
                    obs: &reset.obs,
                    expert_obs: &reset.expert_obs,
                })
                .unwrap();
            env.action_space().check_action(&action).unwrap();
            assert!(
                !t.summary().is_empty() && !t.expert_summary().is_empty(),
                "{}",
                t.name()
            );
        }
    }

    #[test]
    fn every_task_passes_il_cores_env_check() {
        // Random actions, each seed played twice: spaces, bounds, seeding, episode ends.
        for t in tasks() {
            let options = il_core::EnvCheckOptions {
                episodes: 2,
                first_seed: 0,
                max_steps: 300,
            };
            let report = il_core::check_env(t.env().as_mut(), options).unwrap_or_else(|e| panic!("{}: {e}", t.name()));
            assert!(report.steps > 0, "{}", t.name());
        }
    }

    #[test]
    fn names_are_unique_and_point_mass_is_always_there() {
        let names: Vec<&str> = TASKS.iter().map(|t| t.name).collect();
        let unique: std::collections::BTreeSet<&str> = names.iter().copied().collect();
        assert_eq!(unique.len(), names.len(), "{names:?}");
        assert_eq!(task("point-mass").unwrap().name(), "point-mass");
        assert_eq!(tasks().next().unwrap().name(), "point-mass");
    }

    #[test]
    fn unknown_names_list_the_known_ones() {
        let err = task("lunar-landr").unwrap_err().to_string();
        assert!(err.contains("`lunar-landr`") && err.contains("point-mass"), "{err}");
        assert!(matches!(task("nope"), Err(UnknownTask::Unknown { .. })));
    }

    #[test]
    fn a_compiled_out_task_names_its_feature() {
        // With default features every task builds; CI also checks each feature alone, where the
        // others must fail with the feature to enable.
        let cases = [
            ("lunar-lander", cfg!(feature = "lunar-lander"), "lunar-lander"),
            (
                "lunar-lander-continuous",
                cfg!(feature = "lunar-lander"),
                "lunar-lander",
            ),
            ("fetch-reach", cfg!(feature = "fetch"), "fetch"),
            ("fetch-push", cfg!(feature = "fetch"), "fetch"),
            ("fetch-pick-and-place", cfg!(feature = "fetch"), "fetch"),
            ("invaders", cfg!(feature = "invaders"), "invaders"),
            ("invaders-state", cfg!(feature = "invaders"), "invaders"),
        ];
        for (name, compiled, feature) in cases {
            match task(name) {
                Ok(t) => {
                    assert!(compiled, "{name} was found without feature `{feature}`");
                    assert_eq!(t.name(), name);
                    assert!(tasks().any(|t| t.name() == name));
                }
                Err(e) => {
                    assert!(!compiled, "{name} failed with feature `{feature}` on: {e}");
                    assert_eq!(
                        e.to_string(),
                        format!(
                            "environment `{name}` is not compiled in: enable the il-envs cargo feature `{feature}`"
                        )
                    );
                    assert!(tasks().all(|t| t.name() != name));
                    let unknown = task("nope").unwrap_err().to_string();
                    assert!(!unknown.contains(name), "{unknown}");
                }
            }
        }
        assert_eq!(tasks().count(), TASKS.iter().filter(|t| t.makers.is_some()).count());
    }
}
