//! The plan of a reproduction: which figures, with which settings applied to their unchecked
//! run configs, checked once, and where their results live.

use std::path::PathBuf;

use anyhow::bail;

use crate::experiment::{CheckedFigure, Figure, Program, ProtocolName, RunConfig, Source, experiments_dir, figure_ids};
use crate::results::Results;

/// The figures, seeds and settings of `reproduce-figures`.
#[derive(Debug, clap::Args)]
pub struct PlanArgs {
    /// Figures to run (repeatable): fetch-reach, fetch-pick-and-place, fetch-push, lunar-lander,
    /// invaders, invaders-pixels. Default: every figure of `data/experiments/` but invaders-pixels.
    #[arg(long = "figure", value_name = "ID")]
    pub figures: Vec<String>,
    /// Seeds per method (default: the protocol's `seeds` of each figure).
    #[arg(long)]
    pub seeds: Option<usize>,
    /// The protocol: `thesis` (the original's training and evaluation, the thesis's budgets, 5
    /// seeds), `budget` (the same rules, fewer queries and seeds) or `quick` (a smoke test).
    #[arg(long, value_enum, default_value_t = ProtocolName::Thesis)]
    pub protocol: ProtocolName,
    /// Short for `--protocol quick`.
    #[arg(long, conflicts_with = "protocol")]
    pub quick: bool,
    /// Results folder (default: `results/<protocol>`; with `--expert-cmd`, give one).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// An external expert (a command speaking the expert protocol, docs/EXTERNAL.md) labels every
    /// run and plays the expert baseline, instead of each figure's built-in expert. The report
    /// lists it among the deviations.
    #[arg(long)]
    pub expert_cmd: Option<String>,
    /// With `--expert-cmd`: the states picked from one roll-out go to it in one line (the run
    /// config's `"batch": true`).
    #[arg(long, requires = "expert_cmd")]
    pub expert_batch: bool,
    /// With `--expert-cmd`: observations as base64 arrays (`"encoding": "compact"`).
    #[arg(long, requires = "expert_cmd")]
    pub expert_compact: bool,
    /// With `--expert-cmd`: seconds each reply may take (default 10; per state for a batch).
    #[arg(long, requires = "expert_cmd")]
    pub expert_timeout_s: Option<f64>,
}

impl PlanArgs {
    /// The protocol asked for.
    pub fn protocol(&self) -> ProtocolName {
        if self.quick { ProtocolName::Quick } else { self.protocol }
    }
}

/// The chosen figures, checked with the run settings applied, and where their results live.
pub struct Plan {
    /// The figures.
    pub figures: Vec<CheckedFigure>,
    /// Seeds per figure.
    pub seeds: Vec<usize>,
    /// The results folder.
    pub results: Results,
    /// The protocol.
    pub protocol: ProtocolName,
}

impl Plan {
    /// Reads the chosen figures, applies the run settings to their unchecked configs, and checks.
    pub fn new(args: &PlanArgs) -> anyhow::Result<Plan> {
        let listed = figure_ids()?;
        let known: Vec<String> = listed.iter().map(|(id, _)| id.clone()).collect();
        let ids: Vec<String> = if args.figures.is_empty() {
            listed
                .iter()
                .filter(|(_, default)| *default)
                .map(|(id, _)| id.clone())
                .collect()
        } else {
            for id in &args.figures {
                if !known.contains(id) {
                    bail!("unknown figure `{id}`; known figures: {}", known.join(", "));
                }
            }
            known.iter().filter(|k| args.figures.contains(k)).cloned().collect()
        };
        if args.seeds == Some(0) {
            bail!("--seeds 0: must be at least 1");
        }
        let protocol = args.protocol();
        if args.expert_cmd.is_some() && args.out.is_none() {
            bail!(
                "--expert-cmd needs --out: runs labelled by another expert are other runs than those of \
                 results/{protocol}"
            );
        }
        let expert = args.expert_cmd.as_ref().map(|cmd| {
            Source::Program(Program {
                cmd: cmd.clone(),
                timeout_s: args.expert_timeout_s,
                batch: args.expert_batch.then_some(true),
                encoding: args.expert_compact.then_some(il_experts::Encoding::Compact),
                send_obs: None,
            })
        });
        let mut figures = Vec::new();
        let mut seeds = Vec::new();
        for id in ids {
            let mut figure = Figure::read(&experiments_dir().join(&id))?;
            let settings = figure.config.protocols.get(protocol).clone();
            figure.map_runs(|method, c| RunConfig {
                expert: expert.clone().or(c.expert.clone()),
                ..c.with_protocol(&settings, method)
            });
            let figure = figure.check()?;
            seeds.push(args.seeds.unwrap_or(settings.seeds));
            figures.push(figure);
        }
        let out = args
            .out
            .clone()
            .unwrap_or_else(|| crate::project_root().join("results").join(protocol.as_str()));
        Ok(Plan {
            figures,
            seeds,
            results: Results::new(out),
            protocol,
        })
    }

    /// Whether this is the smoke-test protocol.
    pub fn is_quick(&self) -> bool {
        self.protocol == ProtocolName::Quick
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn args(protocol: ProtocolName) -> PlanArgs {
        PlanArgs {
            figures: vec!["lunar-lander".into()],
            seeds: None,
            protocol,
            quick: false,
            out: None,
            expert_cmd: None,
            expert_batch: false,
            expert_compact: false,
            expert_timeout_s: None,
        }
    }

    #[test]
    fn unknown_figures_are_named_with_the_known_ones() {
        let mut a = args(ProtocolName::Quick);
        a.figures = vec!["lunar-landr".into()];
        let e = Plan::new(&a).err().unwrap().to_string();
        assert!(e.contains("`lunar-landr`") && e.contains("lunar-lander"), "{e}");
    }

    #[test]
    fn the_protocol_changes_the_configs_before_they_are_checked() {
        let p = Plan::new(&args(ProtocolName::Quick)).unwrap();
        let quick = &p.figures[0].config.protocols.quick;
        assert_eq!(p.seeds, vec![quick.seeds]);
        for run in &p.figures[0].runs {
            let q = quick.max_queries_of(run.method());
            assert_eq!(run.params().max_queries, q, "{}", run.method());
            assert_eq!(run.config().learner.training.max_steps, quick.max_steps);
        }
        let p = Plan::new(&args(ProtocolName::Thesis)).unwrap();
        assert_eq!(p.seeds, vec![5]);
        assert!(p.results.root().ends_with("results/thesis"));
        for run in &p.figures[0].runs {
            assert_eq!(
                run.config().learner.training.max_steps,
                None,
                "the original's full epochs"
            );
            assert_eq!(run.params().eval_every, 1, "evaluated after every update");
        }
        let queries: Vec<_> = p.figures[0].runs.iter().map(|r| r.params().max_queries).collect();
        let (dagger, qe) = (Some(3500), Some(1000));
        assert_eq!(
            queries,
            [dagger, qe, qe, qe, dagger, qe, qe, qe],
            "LunarLander with its references"
        );
    }

    #[test]
    fn quick_is_short_for_the_quick_protocol() {
        let mut a = args(ProtocolName::Thesis);
        a.quick = true;
        assert_eq!(a.protocol(), ProtocolName::Quick);
    }
}
