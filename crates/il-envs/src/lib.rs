//! Environments for imitation learning, each with its built-in expert beside it.
//!
//! Every environment implements [`il_core::Env`] and comes with the scripted expert that labels
//! it ([`il_core::Expert`]), in the same module, as Gymnasium ships its LunarLander heuristic
//! next to the env: the expert reads the env's privileged state (`expert_obs`) and forecasts
//! with the env's own rules, so the two cannot drift apart.
//!
//! | task names | env | built-in expert |
//! | --- | --- | --- |
//! | `point-mass`, `point-mass-continuous` | [`PointMass`] | [`PointMassExpert`] |
//! | `lunar-lander`, `lunar-lander-continuous` | `LunarLander` | `LunarLanderHeuristic` |
//! | `fetch-reach`, `fetch-push`, `fetch-pick-and-place` | `FetchEnv` | `FetchExpert` |
//! | `invaders`, `invaders-state` | `Invaders` | `InvadersExpert` |
//!
//! [`ExternalEnv`] is any other environment: a program (a Gymnasium env served by the
//! repository's `python/gym_env.py`, say) speaking the env protocol in JSON lines, with every
//! reply checked. It has no built-in expert.
//!
//! [`task`] finds a [`Task`] by name and builds fresh instances of both; [`tasks`] lists the
//! compiled-in ones:
//!
//! ```
//! use il_core::{Env, Expert, Query};
//!
//! let task = il_envs::task("point-mass").unwrap();
//! let (mut env, mut expert) = (task.env(), task.expert());
//! let reset = env.reset(0).unwrap();
//! let action = expert.label(Query { obs: &reset.obs, expert_obs: &reset.expert_obs }).unwrap();
//! env.step(&action).unwrap();
//! assert!(il_envs::tasks().any(|t| t.name() == "point-mass-continuous"));
//! assert!(il_envs::task("no-such-env").unwrap_err().to_string().contains("point-mass"));
//! ```
//!
//! The crate README describes each environment (rules, physics choices, how it departs from
//! the original) and gives its measured figures with the commands that reproduce them; the
//! facts each port follows are in `docs/specs/` of the repository.
//!
//! ## Feature flags
//! Each env family is an additive feature; all are on by default, and `point-mass` is always
//! compiled. A task whose feature is off is not in [`tasks`], and [`task`] names the feature to
//! enable.
//! - `lunar-lander`: `LunarLander`, `LunarLanderHeuristic` and their settings (no extra dependency).
//! - `fetch`: `FetchEnv`, `FetchTask`, `FetchExpert` (pulls in rapier3d).
//! - `invaders`: `Invaders`, `InvadersState`, `InvadersExpert`.

// PointMass uses only discs; the other shapes are for the LunarLander and Fetch pictures.
#[cfg_attr(not(all(feature = "lunar-lander", feature = "fetch")), allow(dead_code))]
mod draw;
mod external;
#[cfg(feature = "fetch")]
mod fetch;
#[cfg(feature = "invaders")]
mod invaders;
#[cfg(feature = "lunar-lander")]
mod lunar_lander;
mod pictures;
mod point_mass;
mod tasks;

#[cfg(test)]
mod golden;

pub use external::{ENV_PROTOCOL, ExternalEnv};
#[cfg(feature = "fetch")]
pub use fetch::{FetchEnv, FetchExpert, FetchTask};
#[cfg(feature = "invaders")]
pub use invaders::{Formation, Invaders, InvadersExpert, InvadersState, ObsKind, STICKY_ACTIONS};
#[cfg(feature = "lunar-lander")]
pub use lunar_lander::{LanderState, LunarLander, LunarLanderHeuristic, RewardParts, SolverSettings, Terrain};
pub use pictures::{action_names, draw_observation};
pub use point_mass::{PointMass, PointMassExpert};
pub use tasks::{BoxedEnv, BoxedExpert, Task, UnknownTask, task, tasks};

// The README's examples are compiled and run as doctests, without being the crate's docs (its
// measured figures would date them); they use every env family.
#[cfg(all(doctest, feature = "lunar-lander", feature = "fetch", feature = "invaders"))]
#[doc = include_str!("../README.md")]
struct ReadmeDoctests;
