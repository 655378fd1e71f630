//! "Deviations from the original": every way a figure's runs differ from the original code and the
//! thesis, generated from the run configs, the protocol and the code's options, never typed per
//! report.
//!
//! Four sources: what this project substitutes for the original's environments and experts (a
//! fact of each registered env), the options whose value differs from the original's behaviour
//! (read from each run config), what the figure's `figure.json` states in `deviations` (what no
//! run config shows, such as the training of the runs the thesis's plot reads), and every setting
//! in which the chosen protocol's configs differ from the `thesis` protocol's (which follows the
//! original code).

use std::collections::BTreeMap;

use serde::Serialize;
use serde_json::Value;

use crate::compare::differences;
use crate::experiment::{CheckedFigure, Figure, ProtocolName, experiments_dir};

/// One difference from the original.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Deviation {
    /// What differs, e.g. `environment` or `learner.head.log_var_min`.
    pub what: String,
    /// The original's behaviour (for a protocol setting: the `thesis` protocol's value).
    pub original: String,
    /// Ours.
    pub ours: String,
    /// The methods it concerns (`all` for every method of the figure).
    pub methods: String,
    /// Why, where there is a reason.
    pub why: String,
}

/// The substitutes for the original's environment and expert of registered env `env`.
fn substitutes(env: &str) -> Vec<Deviation> {
    let d = |what: &str, original: &str, ours: &str, why: &str| Deviation {
        what: what.into(),
        original: original.into(),
        ours: ours.into(),
        methods: "all".into(),
        why: why.into(),
    };
    match env {
        "lunar-lander" | "lunar-lander-continuous" => vec![
            d(
                "environment",
                "Gymnasium LunarLander on Box2D",
                "a port of LunarLander on a Box2D-style solver of our own (il-envs)",
                "no Box2D binding; the port follows the spec formula by formula, solves with Box2D 2.3's \
                 algorithms (sequential impulses, 180/60 iterations, the velocity iterations ending once \
                 the impulses change by at most 1e-6 N s) and starts from Box2D's reset state; \
                 docs/FIDELITY.md compares the heuristic on both from the same 1000 terrains, pushes and \
                 dispersions (mean returns within 2.2 of the original's, shares of returns >= 200 within \
                 0.005, the discrete episodes 3.4 % shorter)",
            ),
            d(
                "expert",
                "Gymnasium's LunarLander heuristic",
                "the same heuristic, ported",
                "",
            ),
        ],
        "fetch-reach" | "fetch-push" | "fetch-pick-and-place" => vec![
            d(
                "environment",
                "Gymnasium-Robotics Fetch on MuJoCo",
                "a Fetch port on rapier3d (il-envs)",
                "no MuJoCo; the gripper follows a servo and a table contact fitted to the original's \
                 response; docs/FIDELITY.md compares both engines on fixed action probes and with \
                 scripted experts over 1000 seeds (each within 3 points of itself on the other engine)",
            ),
            d(
                "expert",
                "DDPG + HER policies trained by the author",
                "scripted controllers (il-envs)",
                "the trained policies are not published; scripted labels are exact (gripper exactly \
                 +-1), which the heteroscedastic learner's log-variance bound accounts for",
            ),
        ],
        "invaders" | "invaders-state" => {
            let mut v = vec![
                d(
                    "environment",
                    "Atari 2600 Space Invaders (gym SpaceInvadersNoFrameskip-v0)",
                    "a Space Invaders game of our own with the Atari interface, sticky actions 0.25",
                    "no emulator or ROM; scores are not comparable with Atari's, only orderings",
                ),
                d(
                    "expert",
                    "a PPO agent (2,486 on Atari)",
                    "a scripted player reading the game state",
                    "the trained agent is not published",
                ),
            ];
            if env == "invaders-state" {
                v.push(d(
                    "observation and learner",
                    "84x84x4 frames, Nature-CNN learner",
                    "74 state features (positions from the cannon, the game's look-ahead of the bombs and of a shot), 3 x 256 MLP learner",
                    "the CNN committee is too slow on a 2-core CPU; `--figure invaders-pixels` runs \
                     the pixel version",
                ));
            }
            v
        }
        _ => Vec::new(),
    }
}

/// The options of one run config whose values differ from the original code's behaviour.
fn options(config: &Value) -> Vec<(String, String, String, String)> {
    let mut out = Vec::new();
    let head = &config["learner"]["head"];
    if head["loss"] == "heteroscedastic"
        && let Some(min) = head["log_var_min"].as_f64()
    {
        out.push((
            "learner.head.log_var_min".into(),
            "unbounded log-variance".into(),
            format!("bounded below by {min}, smoothly: m + sqrt((raw - m)^2 + 1) - 1"),
            "exact expert labels drive an unbounded log-variance to overflow (NaN losses); the \
             smooth bound keeps a gradient everywhere but at its least value, where exact labels rest"
                .into(),
        ));
    }
    if config["selector"]["name"] == "uniform" {
        out.push((
            "selector uniform".into(),
            "samples B pool states with replacement".into(),
            "without replacement".into(),
            "the thesis text describes a sample without replacement".into(),
        ));
    }
    if config["selector"]["name"] == "density" {
        out.push((
            "selector density".into(),
            "densities over all visited states, utilities over learner-driven ones".into(),
            "both over the learner-driven states".into(),
            "keeps the two aligned".into(),
        ));
    }
    out
}

/// Every deviation of `figure`'s runs under `protocol` with `seeds` seeds per method.
pub fn of_figure(figure: &CheckedFigure, protocol: ProtocolName, seeds: usize) -> anyhow::Result<Vec<Deviation>> {
    let mut out = substitutes(&figure.config.env);
    // An external expert (`reproduce-figures --expert-cmd`) labels instead of the built-in one.
    let expert = figure.runs.first().and_then(|r| r.config().expert.clone());
    if let Some(expert) = &expert {
        let row = Deviation {
            what: "expert".into(),
            original: String::new(),
            ours: format!("{expert} (an external program, `--expert-cmd`)"),
            methods: "all".into(),
            why: "chosen on the command line".into(),
        };
        match out.iter_mut().find(|d| d.what == "expert") {
            Some(d) => {
                d.ours = row.ours;
                d.why = row.why;
            }
            None => out.push(row),
        }
    }
    let configs = figure
        .runs
        .iter()
        .map(|r| r.config().as_written())
        .collect::<anyhow::Result<Vec<_>>>()?;
    // Options, merged over the methods that use them.
    let mut by_option: BTreeMap<(String, String, String, String), Vec<String>> = BTreeMap::new();
    for (run, config) in figure.runs.iter().zip(&configs) {
        for option in options(config) {
            by_option.entry(option).or_default().push(run.method().to_string());
        }
    }
    for ((what, original, ours, why), methods) in by_option {
        out.push(Deviation {
            what,
            original,
            ours,
            methods: methods.join(", "),
            why,
        });
    }
    // What the figure states (differences no run config shows).
    for d in &figure.config.deviations {
        out.push(Deviation {
            what: d.what.clone(),
            original: d.original.clone(),
            ours: d.ours.clone(),
            methods: if d.methods.is_empty() {
                "all".into()
            } else {
                d.methods.join(", ")
            },
            why: d.why.clone(),
        });
    }
    // The protocol against the thesis protocol.
    let thesis = figure.config.protocols.get(ProtocolName::Thesis);
    if protocol != ProtocolName::Thesis || seeds != thesis.seeds {
        if seeds != thesis.seeds {
            out.push(Deviation {
                what: "seeds per method".into(),
                original: thesis.seeds.to_string(),
                ours: seeds.to_string(),
                methods: "all".into(),
                why: format!("the `{protocol}` protocol"),
            });
        }
        let mut reference = Figure::read(&experiments_dir().join(&figure.config.id))?;
        // The expert is the same in both (a `--expert-cmd` row is above): only the protocol differs.
        reference.map_runs(|method, c| crate::experiment::RunConfig {
            expert: expert.clone(),
            ..c.with_protocol(thesis, method)
        });
        for (run, config) in figure.runs.iter().zip(&configs) {
            let Some((_, _, theirs)) = reference.runs.iter().find(|(m, _, _)| m == run.method()) else {
                continue;
            };
            // The task revisions say which build ran, not how: they are no deviation.
            let mut ours = config.clone();
            if let Some(o) = ours.as_object_mut() {
                o.remove("revisions");
            }
            for (what, values) in differences(&[theirs.as_written()?, ours]) {
                let [original, ours] = <[String; 2]>::try_from(values).expect("one value per config");
                if let Some(d) = out
                    .iter_mut()
                    .find(|d| d.what == what && d.original == original && d.ours == ours)
                {
                    d.methods = format!("{}, {}", d.methods, run.method());
                } else {
                    out.push(Deviation {
                        what,
                        original,
                        ours,
                        methods: run.method().to_string(),
                        why: format!("the `{protocol}` protocol"),
                    });
                }
            }
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plan::{Plan, PlanArgs};

    fn plan(protocol: ProtocolName, figure: &str) -> Plan {
        Plan::new(&PlanArgs {
            figures: vec![figure.into()],
            seeds: None,
            protocol,
            quick: false,
            out: None,
            expert_cmd: None,
            expert_batch: false,
            expert_compact: false,
            expert_timeout_s: None,
        })
        .unwrap()
    }

    #[test]
    fn the_thesis_protocol_lists_only_substitutes_and_options() {
        let p = plan(ProtocolName::Thesis, "fetch-pick-and-place");
        let d = of_figure(&p.figures[0], ProtocolName::Thesis, 5).unwrap();
        let whats: Vec<&str> = d.iter().map(|d| d.what.as_str()).collect();
        assert!(whats.contains(&"environment") && whats.contains(&"expert"), "{whats:?}");
        let bound = d.iter().find(|d| d.what == "learner.head.log_var_min").unwrap();
        // Every line of the thesis's PickAndPlace figure has the heteroscedastic learner; the MSE
        // learner's two reference runs have no log-variance.
        assert_eq!(
            bound.methods,
            "dagger-concrete, uniform-concrete, uncertainty, uncertainty-density"
        );
        let stated = d.iter().find(|d| d.what == "learning rate and length scale").unwrap();
        assert_eq!(stated.methods, bound.methods, "stated for the thesis's lines");
        assert!(
            !whats.iter().any(|w| w.starts_with("loop.") || w.starts_with("seeds")),
            "{whats:?}"
        );
    }

    #[test]
    fn an_external_expert_is_listed_once_in_place_of_the_built_in_one() {
        let p = Plan::new(&PlanArgs {
            figures: vec!["lunar-lander".into()],
            seeds: None,
            protocol: ProtocolName::Quick,
            quick: false,
            out: Some(std::env::temp_dir().join("qe-deviations-expert")),
            expert_cmd: Some("python3 my_expert.py".into()),
            expert_batch: false,
            expert_compact: false,
            expert_timeout_s: None,
        })
        .unwrap();
        let d = of_figure(&p.figures[0], ProtocolName::Quick, 1).unwrap();
        let experts: Vec<&Deviation> = d.iter().filter(|d| d.what == "expert").collect();
        assert_eq!(experts.len(), 1, "{d:?}");
        assert_eq!(experts[0].original, "Gymnasium's LunarLander heuristic");
        assert!(
            experts[0].ours.starts_with("`python3 my_expert.py`"),
            "{:?}",
            experts[0]
        );
        assert!(p.figures[0].runs.iter().all(|r| r.config().expert.is_some()));
    }

    #[test]
    fn a_cheaper_protocol_lists_every_setting_it_changes() {
        let p = plan(ProtocolName::Quick, "lunar-lander");
        let d = of_figure(&p.figures[0], ProtocolName::Quick, 1).unwrap();
        let find = |what: &str| d.iter().find(|d| d.what == what);
        assert_eq!(find("seeds per method").unwrap().ours, "1");
        let steps = find("learner.training.max_steps").expect("quick caps the training");
        assert_eq!(steps.ours, "10");
        assert_eq!(
            steps.methods,
            "dagger, uniform, qbc, qbc-density, dagger-20-epochs, uniform-2-epochs, qbc-2-epochs, qbc-density-2-epochs"
        );
        assert!(d.iter().any(|d| d.what == "loop.max_queries"), "{d:#?}");
    }
}
