//! The named protocols of a figure (`thesis`, `budget`, `quick`): seeds, query limits by method,
//! and the evaluation and training settings every method of the figure shares.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

/// The named protocols every figure defines.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum ProtocolName {
    /// The original code's protocol: its training (10 full epochs per update), evaluation after
    /// every update, the thesis's query budgets, 5 seeds.
    Thesis,
    /// A cheaper protocol for a laptop that keeps every comparison fair: every method of a figure
    /// trains, evaluates and stops by the same rule.
    Budget,
    /// A smoke test: few queries, seeds and evaluation episodes. Not a reproduction.
    Quick,
}

impl ProtocolName {
    /// The name on the command line and in folder names.
    pub fn as_str(self) -> &'static str {
        match self {
            ProtocolName::Thesis => "thesis",
            ProtocolName::Budget => "budget",
            ProtocolName::Quick => "quick",
        }
    }
}

impl std::fmt::Display for ProtocolName {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// One protocol of a figure: how many seeds, how long and how often evaluated. It changes every
/// method of the figure by the same rule (only the query limit may differ by method, as the
/// thesis's budgets do).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProtocolConfig {
    /// Seeds per method (seeds 0..n).
    pub seeds: usize,
    /// Episodes of the expert baseline.
    pub expert_episodes: usize,
    /// The query limit of each method by id; `default` for the methods not named.
    pub max_queries: BTreeMap<String, u64>,
    /// Evaluation episodes of every method (absent: the figure's defaults).
    #[serde(default)]
    pub eval_episodes: Option<usize>,
    /// Evaluate every this many updates, every method alike (absent: the figure's defaults).
    #[serde(default)]
    pub eval_every: Option<usize>,
    /// Cap every update of every method at this many gradient steps (absent: the figure's
    /// training, the original's full epochs).
    #[serde(default)]
    pub max_steps: Option<usize>,
    /// A cap on episode length (for long-episode games).
    #[serde(default)]
    pub max_episode_steps: Option<usize>,
}

impl ProtocolConfig {
    /// The query limit of method `method`.
    pub fn max_queries_of(&self, method: &str) -> Option<u64> {
        self.max_queries
            .get(method)
            .or_else(|| self.max_queries.get("default"))
            .copied()
    }
}

/// The three protocols of a figure.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Protocols {
    /// The original's protocol (the default of `reproduce-figures`).
    pub thesis: ProtocolConfig,
    /// The fair, cheaper one.
    pub budget: ProtocolConfig,
    /// The smoke test.
    pub quick: ProtocolConfig,
}

impl Protocols {
    /// The protocol named `name`.
    pub fn get(&self, name: ProtocolName) -> &ProtocolConfig {
        match name {
            ProtocolName::Thesis => &self.thesis,
            ProtocolName::Budget => &self.budget,
            ProtocolName::Quick => &self.quick,
        }
    }
}
