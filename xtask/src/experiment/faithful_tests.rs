//! The shipped experiment files under the `thesis` protocol hold the original code's settings
//! (`docs/specs/protocol.md`): a test per rule, so that a file edited away from the original
//! fails here rather than in a report.

use il_core::{BetaSchedule, BudgetSchedule};
use il_nets::{DropoutConfig, GaussianLoss, HeadConfig, LargeBatches};
use il_select::SelectorConfig;

use super::{CheckedFigure, Figure, ProtocolName, experiments_dir, figure_ids};

fn thesis_figures() -> Vec<CheckedFigure> {
    figure_ids()
        .unwrap()
        .into_iter()
        .map(|(id, _)| {
            let mut figure = Figure::read(&experiments_dir().join(&id)).unwrap();
            let thesis = figure.config.protocols.get(ProtocolName::Thesis).clone();
            figure.map_runs(|method, c| c.with_protocol(&thesis, method));
            figure.check().unwrap()
        })
        .collect()
}

fn is_fetch(f: &CheckedFigure) -> bool {
    f.config.env.starts_with("fetch")
}

fn is_invaders(f: &CheckedFigure) -> bool {
    f.config.env.starts_with("invaders")
}

#[test]
fn every_update_trains_10_full_epochs_of_32_with_adam_at_1e_3_and_is_evaluated() {
    for f in thesis_figures() {
        for run in &f.runs {
            let (t, l) = (&run.config().learner.training, &run.config().loop_config);
            let at = format!("{}/{}", f.config.id, run.method());
            // The references with the epochs the names of the thesis's plotted runs give (on
            // LunarLander and Push); every other method trains the original code's 10.
            let epochs = match (f.config.id.as_str(), run.method()) {
                ("lunar-lander", "dagger-20-epochs") => 20,
                ("lunar-lander", "uniform-2-epochs" | "qbc-2-epochs" | "qbc-density-2-epochs") => 2,
                ("fetch-push", "uncertainty-1-epoch" | "uncertainty-density-1-epoch") => 1,
                _ => 10,
            };
            assert_eq!((t.epochs, t.batch_size, t.learning_rate), (epochs, 32, 1e-3), "{at}");
            assert_eq!(t.max_steps, None, "{at}: full epochs");
            assert_eq!(l.eval_every, 1, "{at}: evaluated after every update");
            let episodes = if is_invaders(&f) { 1 } else { 5 };
            assert_eq!(l.eval_episodes, episodes, "{at}");
            assert_eq!(l.max_episode_steps, None, "{at}: whole episodes");
            assert_eq!(l.episodes_per_iteration, 1, "{at}");
        }
        // 5 seeds, but for Invaders from pixels (the thesis ran one): 1, what a 2-core CPU runs
        // in a session.
        let seeds = match f.config.id.as_str() {
            "invaders-pixels" => 1,
            _ => 5,
        };
        assert_eq!(f.config.protocols.thesis.seeds, seeds, "{}", f.config.id);
    }
}

#[test]
fn pool_mode_roll_outs_act_on_32_passes_and_classic_dagger_on_the_deterministic_net() {
    for f in thesis_figures() {
        for run in &f.runs {
            let c = run.config();
            let at = format!("{}/{}", f.config.id, run.method());
            let classic = c.selector == SelectorConfig::All;
            assert_eq!(c.learner.act_passes, if classic { 0 } else { 32 }, "{at}");
            assert_eq!(c.learner.eval_passes, None, "{at}: the original's evaluation rule");
            assert_eq!(c.learner.committee_passes, 32, "{at}");
        }
    }
}

#[test]
fn only_the_fetch_tasks_start_with_an_expert_demonstration() {
    for f in thesis_figures() {
        for run in &f.runs {
            let at = format!("{}/{}", f.config.id, run.method());
            let l = &run.config().loop_config;
            if f.config.is_reference(run.method()) {
                continue; // the behaviour-cloning reference: the expert drives throughout
            }
            if is_fetch(&f) {
                assert_eq!(l.beta, BetaSchedule::ExpertFirst, "{at}");
                assert_eq!(l.success_hold, Some(5), "{at}: 5 successful steps end an episode");
            } else {
                assert_eq!(l.beta, BetaSchedule::Constant { beta: 0.0 }, "{at}: the learner drives");
            }
            let b = if is_invaders(&f) { 30 } else { 1 };
            assert_eq!(l.budget, BudgetSchedule::Constant { per_iteration: b }, "{at}");
        }
    }
}

#[test]
fn l2_clipping_dropout_and_heads_are_the_originals() {
    for f in thesis_figures() {
        for run in &f.runs {
            let n = &run.config().learner;
            let t = &n.training;
            let at = format!("{}/{}", f.config.id, run.method());
            match (&n.head, n.dropout) {
                (HeadConfig::Categorical { .. }, DropoutConfig::Mc { rate }) => {
                    assert_eq!((t.l2, t.grad_clip_norm, rate), (1e-4, Some(10.0), 0.05), "{at}");
                }
                (HeadConfig::Gaussian { loss, .. }, DropoutConfig::Mc { rate }) => {
                    assert_eq!(*loss, GaussianLoss::Mse, "{at}");
                    assert_eq!((t.l2, t.grad_clip_norm, rate), (1e-5, Some(0.5), 0.05), "{at}");
                }
                (HeadConfig::Gaussian { loss, .. }, DropoutConfig::Concrete { .. }) => {
                    assert_eq!(*loss, GaussianLoss::Heteroscedastic, "{at}");
                    assert_eq!(n.dropout, DropoutConfig::concrete(), "{at}");
                    assert_eq!((t.l2, t.grad_clip_norm), (0.0, Some(50.0)), "{at}: no L2, clipping 50");
                }
                other => panic!("{at}: a learner the original does not have: {other:?}"),
            }
            let large = is_invaders(&f).then_some(LargeBatches {
                above_labels: 10_000,
                batch_size: 1024,
            });
            assert_eq!(t.large_batches, large, "{at}");
        }
    }
}

#[test]
fn each_fetch_line_has_the_learner_of_the_runs_the_thesis_plots() {
    // The original's plot scripts (docs/specs/protocol.md): Reach and PickAndPlace read
    // concrete-dropout runs for every line; Push reads an MSE-learner DAgger and concrete-dropout
    // QE-DAgger lines. The MSE runs beside them are references of ours; a reference that stands
    // for a thesis line trained another way has that line's learner.
    let mut seen = 0;
    for f in thesis_figures().into_iter().filter(is_fetch) {
        let learner_of = |method: &str| {
            let run = f.runs.iter().find(|r| r.method() == method).unwrap();
            run.config().learner.clone()
        };
        for run in &f.runs {
            let at = format!("{}/{}", f.config.id, run.method());
            let concrete = matches!(run.config().learner.dropout, DropoutConfig::Concrete { .. });
            let classic = run.config().selector == SelectorConfig::All;
            if let Some(line) = f.config.thesis_line_of.get(run.method()) {
                let (mut ours, theirs) = (run.config().learner.clone(), learner_of(line));
                ours.training.epochs = theirs.training.epochs;
                assert_eq!(ours, theirs, "{at}: {line}'s learner but for the epochs");
                continue;
            }
            if f.config.is_reference(run.method()) {
                assert!(!concrete, "{at}: the references show the MSE learner");
                continue;
            }
            let plotted = !(f.config.id == "fetch-push" && classic);
            assert_eq!(concrete, plotted, "{at}");
            seen += 1;
        }
    }
    assert_eq!(seen, 12, "4 lines in each Fetch figure");
}

#[test]
fn the_thesis_budgets_are_the_ones_its_claims_need() {
    let budgets = [
        ("fetch-reach", 1000, 1000),
        ("fetch-pick-and-place", 4000, 2000),
        ("fetch-push", 15000, 5000),
        ("lunar-lander", 3500, 1000),
    ];
    for f in thesis_figures() {
        let Some(&(_, dagger, qe)) = budgets.iter().find(|(id, _, _)| *id == f.config.id) else {
            continue;
        };
        for run in &f.runs {
            let want = if run.config().selector == SelectorConfig::All {
                dagger
            } else {
                qe
            };
            assert_eq!(run.params().max_queries, Some(want), "{}/{}", f.config.id, run.method());
        }
    }
}
