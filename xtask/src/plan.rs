//! The plan of a reproduction: which figures, with which settings applied to their unchecked
//! run configs, checked once, and where their results live.

use std::path::PathBuf;

use anyhow::bail;

use crate::experiment::{CheckedFigure, Figure, experiments_dir, figure_ids};
use crate::results::Results;

/// The figures, seeds and settings of `reproduce-figures`.
#[derive(Debug, clap::Args)]
pub struct PlanArgs {
    /// Figures to run (repeatable): fetch-reach, fetch-pick-and-place, fetch-push, lunar-lander,
    /// invaders, invaders-pixels. Default: every figure of `data/experiments/` but invaders-pixels.
    #[arg(long = "figure", value_name = "ID")]
    pub figures: Vec<String>,
    /// Seeds per method (default: each figure's `seeds`, or its `quick.seeds` with --quick).
    #[arg(long)]
    pub seeds: Option<usize>,
    /// Shrink every figure (fewer queries, seeds, evaluation episodes): a smoke test, marked as such.
    #[arg(long)]
    pub quick: bool,
    /// Results folder (default: `results/reproduction`, or `results/quick` with --quick).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Train every update for all its epochs, as the original code (slow); results go to their
    /// own folder unless --out is given.
    #[arg(long)]
    pub original_training: bool,
}

/// The chosen figures, checked with the run settings applied, and where their results live.
pub struct Plan {
    /// The figures.
    pub figures: Vec<CheckedFigure>,
    /// Seeds per figure.
    pub seeds: Vec<usize>,
    /// The results folder.
    pub results: Results,
    /// Whether this is a `--quick` run.
    pub quick: bool,
    /// Whether the runs use the original full-epoch training.
    pub original_training: bool,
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
        let mut figures = Vec::new();
        let mut seeds = Vec::new();
        for id in ids {
            let mut figure = Figure::read(&experiments_dir().join(&id))?;
            if args.quick {
                let quick = figure.config.quick.clone();
                figure.map_runs(|c| c.quick(&quick));
            }
            if args.original_training {
                figure.map_runs(|c| c.original_training());
            }
            let figure = figure.check()?;
            seeds.push(args.seeds.unwrap_or(if args.quick {
                figure.config.quick.seeds
            } else {
                figure.config.seeds
            }));
            figures.push(figure);
        }
        let default_out = match (args.quick, args.original_training) {
            (true, false) => "results/quick",
            (true, true) => "results/quick-original-training",
            (false, false) => "results/reproduction",
            (false, true) => "results/original-training",
        };
        let out = args
            .out
            .clone()
            .unwrap_or_else(|| crate::project_root().join(default_out));
        Ok(Plan {
            figures,
            seeds,
            results: Results::new(out),
            quick: args.quick,
            original_training: args.original_training,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn args(quick: bool, original_training: bool) -> PlanArgs {
        PlanArgs {
            figures: vec!["lunar-lander".into()],
            seeds: None,
            quick,
            out: None,
            original_training,
        }
    }

    #[test]
    fn unknown_figures_are_named_with_the_known_ones() {
        let mut a = args(true, false);
        a.figures = vec!["lunar-landr".into()];
        let e = Plan::new(&a).err().unwrap().to_string();
        assert!(e.contains("`lunar-landr`") && e.contains("lunar-lander"), "{e}");
    }

    #[test]
    fn quick_settings_change_the_configs_before_they_are_checked() {
        let p = Plan::new(&args(true, false)).unwrap();
        let quick = &p.figures[0].config.quick;
        for run in &p.figures[0].runs {
            assert_eq!(run.params().max_queries, Some(quick.max_queries), "{}", run.method());
            assert_eq!(run.config().loop_config.max_queries, Some(quick.max_queries));
        }
        let p = Plan::new(&args(false, true)).unwrap();
        assert!(
            p.figures[0]
                .runs
                .iter()
                .all(|r| r.config().learner.training.max_steps.is_none())
        );
    }
}
