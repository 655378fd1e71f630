//! The shipped selectors in the loop: over random configs, the loop's `queries` and
//! `total_queries` equal il-experts' `Counting` expert's count and `expert-driven steps +
//! min(B, learner-driven states)` (all learner-driven states for `all`).

// Built with one selector feature at a time in CI, where some helpers go unused.
#![allow(dead_code)]

use il_core::rand::{RngExt, SeedableRng};
use il_core::{
    Action, BetaSchedule, BudgetSchedule, CategoricalCommittee, Check, Committee, Env, EnvError, Expert, ExpertError,
    GaussianCommittee, LabelledSet, Learner, LearnerError, LoopConfig, Observation, Policy, QeDagger, Query, Reset,
    SeedStreams, SeededRng, Selector, Space, Step, Stream, UpdateStats,
};
use il_experts::Counting;

use crate::BoxedSelector;

/// Episodes of `1 + seed % max_len` steps whatever the actions; observations `[seed % 97, t]`.
struct Line {
    obs_space: Space,
    act_space: Space,
    max_len: u64,
    seed: u64,
    len: u64,
    t: u64,
}

impl Line {
    fn new(max_len: u64) -> Self {
        Line {
            obs_space: Space::unbounded(vec![2]).unwrap(),
            act_space: Space::discrete(3).unwrap(),
            max_len,
            seed: 0,
            len: 0,
            t: 0,
        }
    }

    fn obs(&self) -> Observation {
        Observation::vector(vec![(self.seed % 97) as f32, self.t as f32])
    }
}

impl Env for Line {
    fn observation_space(&self) -> &Space {
        &self.obs_space
    }
    fn action_space(&self) -> &Space {
        &self.act_space
    }
    fn reset(&mut self, seed: u64) -> Result<Reset, EnvError> {
        (self.seed, self.len, self.t) = (seed, 1 + seed % self.max_len, 0);
        Ok(Reset::new(self.obs()))
    }
    fn step(&mut self, _: &Action) -> Result<Step, EnvError> {
        self.t += 1;
        Ok(Step::new(self.obs(), 1.0, self.t >= self.len, false))
    }
}

struct Zero;
impl Expert for Zero {
    fn label(&mut self, _: Query<'_>) -> Result<Action, ExpertError> {
        Ok(Action::Discrete(0))
    }
}

/// A learner with a committee of either kind whose disagreement depends on the state and on
/// the selection stream, so that ranking selectors pick different states each time.
struct Committeed {
    gaussian: bool,
}

impl Policy for Committeed {
    fn act(&mut self, _: &Observation) -> Result<Action, LearnerError> {
        Ok(Action::Discrete(1))
    }
}

impl Learner for Committeed {
    fn update(&mut self, _: &LabelledSet, _: &mut SeededRng) -> Result<UpdateStats, LearnerError> {
        Ok(UpdateStats::default())
    }

    fn committee(&mut self, states: &[&Observation], rng: &mut SeededRng) -> Result<Committee, LearnerError> {
        let mut flat = Vec::new();
        for s in states {
            let t = s.to_vec()[1];
            let d = ((t * 0.37).sin().abs() + 0.1 * rng.random::<f32>()).min(1.0);
            if self.gaussian {
                flat.extend([d, -d, 0.5 * d, 0.0, 0.0, d]);
            } else {
                flat.extend([1.0 - d, d, 0.0, d, 1.0 - d, 0.0]);
            }
        }
        Ok(if self.gaussian {
            Committee::Gaussian(GaussianCommittee::new(states.len(), 3, 2, flat, None)?)
        } else {
            Committee::Categorical(CategoricalCommittee::new(states.len(), 2, 3, flat)?)
        })
    }
}

/// Every selector this build ships, by config, with the committee kind it reads.
fn shipped() -> Vec<(&'static str, bool)> {
    let mut all = Vec::new();
    if cfg!(feature = "all") {
        all.push((r#"{"name": "all"}"#, false));
    }
    if cfg!(feature = "uniform") {
        all.push((r#"{"name": "uniform"}"#, false));
    }
    if cfg!(feature = "qbc") {
        all.push((r#"{"name": "qbc", "measure": "jensen_shannon"}"#, false));
        all.push((r#"{"name": "qbc", "measure": "kl_to_consensus"}"#, false));
        all.push((r#"{"name": "qbc", "measure": "entropy"}"#, false));
    }
    if cfg!(feature = "uncertainty") {
        all.push((r#"{"name": "uncertainty", "rule": "sum"}"#, true));
        all.push((r#"{"name": "uncertainty", "rule": "norm"}"#, true));
    }
    if cfg!(all(feature = "density", feature = "qbc")) {
        all.push((r#"{"name": "density", "inner": {"name": "qbc"}, "weight": 1.0}"#, false));
    }
    if cfg!(all(feature = "density", feature = "uncertainty")) {
        all.push((
            r#"{"name": "density", "inner": {"name": "uncertainty"}, "similarity": {"kind": "gaussian", "bandwidth": 2.0}}"#,
            true,
        ));
    }
    all
}

/// The selectors built from [`shipped`], plus (with `uniform` and `qbc`) a uniform selector
/// scored by QBC, and (with `density`) density weighting of a test utility.
fn selectors() -> Vec<(String, BoxedSelector, bool)> {
    #[allow(unused_mut)] // only some feature builds add to it
    let mut out: Vec<(String, BoxedSelector, bool)> = shipped()
        .into_iter()
        .map(|(json, gaussian)| {
            let config = serde_json::from_str(json).unwrap();
            (json.to_string(), crate::build(&config).unwrap(), gaussian)
        })
        .collect();
    #[cfg(all(feature = "uniform", feature = "qbc"))]
    {
        let score = crate::SelectorConfig::Qbc {
            measure: crate::QbcMeasure::JensenShannon,
        };
        let at = il_core::FieldPath::root();
        let s = crate::build_with_score(&crate::SelectorConfig::Uniform, Some(&score), &at).unwrap();
        out.push(("uniform scored by qbc".into(), s, false));
    }
    #[cfg(feature = "density")]
    out.push((
        "density of a test utility".into(),
        Box::new(crate::TopB(crate::DensityWeighted::new(StepUtility, 2.0))),
        false,
    ));
    out
}

/// The utility `1 + step` of a state.
struct StepUtility;

impl crate::Utility for StepUtility {
    fn name(&self) -> &str {
        "step"
    }
    fn utilities(
        &mut self,
        pool: &il_core::Pool,
        states: &[usize],
        _: &mut dyn Learner,
        _: &mut SeededRng,
    ) -> Result<Vec<f64>, il_core::SelectError> {
        Ok(states.iter().map(|&i| 1.0 + pool.entries()[i].step as f64).collect())
    }
}

fn random_config(rng: &mut SeededRng) -> (LoopConfig, u64) {
    fn prob(rng: &mut SeededRng) -> f64 {
        [0.0, 1.0, rng.random::<f64>()][rng.random_range(0..3)]
    }
    let beta = match rng.random_range(0..4) {
        0 => BetaSchedule::ExpertFirst,
        1 => BetaSchedule::Constant { beta: prob(rng) },
        2 => BetaSchedule::Linear {
            start: prob(rng),
            end: prob(rng),
            iterations: rng.random_range(2..6),
        },
        _ => BetaSchedule::Exponential { p: prob(rng) },
    };
    let budget = if rng.random::<bool>() {
        BudgetSchedule::Constant {
            per_iteration: rng.random_range(1..6),
        }
    } else {
        BudgetSchedule::LinearRamp {
            start: rng.random_range(1..4),
            end: rng.random_range(1..9),
            iterations: rng.random_range(2..5),
        }
    };
    let config = LoopConfig {
        episodes_per_iteration: rng.random_range(1..3),
        beta,
        budget,
        eval_episodes: 0,
        max_episode_steps: rng.random::<bool>().then(|| rng.random_range(1..8)),
        ..LoopConfig::qe_dagger(rng.random_range(1..6), 1)
    };
    (config, rng.random_range(1..11))
}

/// Expert-driven steps and learner-driven states of iteration `i`, replayed from the seeds.
fn replay(config: &LoopConfig, seed: u64, i: usize, max_len: u64) -> (u64, u64) {
    let streams = SeedStreams::new(seed);
    let (mut expert, mut learner) = (0, 0);
    for ep in 0..config.episodes_per_iteration as u64 {
        let env_seed = streams.seed(Stream::Rollout, i as u64, ep);
        let len = (1 + env_seed % max_len).min(config.max_episode_steps.map_or(u64::MAX, |m| m as u64));
        let mut coin = streams.rng(Stream::Mixing, i as u64, ep);
        for _ in 0..len {
            if coin.random::<f64>() < config.beta.beta(i) {
                expert += 1;
            } else {
                learner += 1;
            }
        }
    }
    (expert, learner)
}

#[test]
fn every_shipped_selector_is_charged_expert_steps_plus_min_budget_learner_states() {
    let count = selectors().len();
    // Each feature build runs at least one selector of its own.
    assert!(count > 0);
    let mut budget_bound = 0;
    for k in 0..count {
        for case in 0..60u64 {
            let mut rng = SeededRng::seed_from_u64(case);
            let (config, max_len) = random_config(&mut rng);
            let seed = 100 + case;
            let (name, selector, gaussian) = selectors().swap_remove(k);
            let everything = selector.labels_everything();
            assert_eq!(everything, name.contains("\"all\""), "{name}");
            let expert = Counting::new(Zero);
            let counter = expert.counter();
            let why = format!("{name}, case {case}: {config:?}, episodes up to {max_len} steps");
            let mut run = QeDagger::new(
                config.check().unwrap(),
                seed,
                Line::new(max_len),
                expert,
                Committeed { gaussian },
                selector,
            );
            let mut total = 0;
            run.run(|r| {
                let (expert, learner) = replay(&config, seed, r.iteration, max_len);
                let b = config.budget.budget(r.iteration) as u64;
                budget_bound += usize::from(learner > b);
                let picked = if everything { learner } else { learner.min(b) };
                total += expert + picked;
                assert_eq!(r.queries, expert + picked, "iteration {}: {why}", r.iteration);
                assert_eq!(r.total_queries, total, "iteration {}: {why}", r.iteration);
                assert_eq!(counter.answered(), total, "iteration {}: {why}", r.iteration);
                assert_eq!(r.labelled as u64, total, "iteration {}: {why}", r.iteration);
            })
            .unwrap();
            assert_eq!(counter.failed(), 0, "{why}");
            assert_eq!(run.state().iteration, config.iterations, "{why}");
        }
    }
    assert!(budget_bound > 0, "no case where the budget binds");
}
