//! Bad input stops the loop with an error that says what and where, and keeps every label
//! gathered before it.

use il_core::{
    Action, Check, Env, EnvError, Expert, ExpertError, Learner, LoopConfig, LoopError, Observation, Pick, Pool,
    QeDagger, Query, Reset, SeededRng, SelectError, Selection, Selector, Space, Step,
};
use il_envs::{PointMass, PointMassExpert};
use il_select::Uniform;

use crate::common::OffsetNearestNeighbour;

/// PointMass whose observation turns NaN at global step `at`.
struct NanAt {
    inner: PointMass,
    steps: usize,
    at: usize,
}

impl Env for NanAt {
    fn observation_space(&self) -> &Space {
        self.inner.observation_space()
    }
    fn action_space(&self) -> &Space {
        self.inner.action_space()
    }
    fn reset(&mut self, seed: u64) -> Result<Reset, EnvError> {
        self.inner.reset(seed)
    }
    fn step(&mut self, action: &Action) -> Result<Step, EnvError> {
        self.steps += 1;
        let mut step = self.inner.step(action)?;
        if self.steps >= self.at {
            let mut v = step.obs.to_vec();
            v[2] = f32::NAN;
            step.obs = Observation::vector(v);
        }
        Ok(step)
    }
}

/// The PointMass expert, until it has answered `answers` queries; then it fails, or answers
/// nonsense.
struct Flaky {
    answers: usize,
    nonsense: bool,
}

impl Expert for Flaky {
    fn label(&mut self, query: Query<'_>) -> Result<Action, ExpertError> {
        if self.answers == 0 {
            return if self.nonsense {
                Ok(Action::Discrete(9))
            } else {
                Err(ExpertError::new("expert process exited with status 1"))
            };
        }
        self.answers -= 1;
        PointMassExpert::Discrete.label(query)
    }
}

/// Picks the first learner state twice.
struct Duplicating;

impl Selector for Duplicating {
    fn name(&self) -> &str {
        "duplicating"
    }
    fn select(
        &mut self,
        pool: &Pool,
        _: &mut dyn Learner,
        _: usize,
        _: &mut SeededRng,
    ) -> Result<Selection, SelectError> {
        let i = pool.learner_indices()[0];
        Ok(Selection {
            picks: vec![
                Pick {
                    index: i,
                    utility: None,
                },
                Pick {
                    index: i,
                    utility: None,
                },
            ],
        })
    }
}

fn config() -> il_core::LoopParams {
    config_with_budget(1)
}

fn config_with_budget(b: usize) -> il_core::LoopParams {
    let mut c = LoopConfig::qe_dagger(20, b);
    c.eval_episodes = 0;
    c.check().unwrap()
}

#[test]
fn a_nan_observation_names_the_value_and_the_step() {
    let env = NanAt {
        inner: PointMass::discrete(),
        steps: 0,
        at: 5,
    };
    let mut run = QeDagger::new(
        config(),
        0,
        env,
        PointMassExpert::Discrete,
        OffsetNearestNeighbour::default(),
        Uniform,
    );
    let err = run.iterate().unwrap_err();
    assert!(matches!(err, LoopError::BadObservation { .. }), "{err:?}");
    let msg = err.to_string();
    assert!(
        msg.contains("iteration 1, rollout episode 0, step 4") && msg.contains("index 2 is NaN"),
        "{msg}"
    );
    // The expert labelled the states of steps 0 to 4 before taking them: those five are kept.
    assert_eq!(run.labelled().len(), 5);
    assert_eq!(run.state().total_queries, 5);
}

/// A QE-DAgger run (uniform, B = 1) on PointMass whose expert is `Flaky`.
fn flaky_run(answers: usize, nonsense: bool) -> QeDagger<PointMass, Flaky, OffsetNearestNeighbour, Uniform> {
    QeDagger::new(
        config(),
        1,
        PointMass::discrete(),
        Flaky { answers, nonsense },
        OffsetNearestNeighbour::default(),
        Uniform,
    )
}

#[test]
fn a_failing_expert_keeps_the_labels_gathered_before() {
    let mut run = flaky_run(30, false);
    let mut finished = 0;
    let err = loop {
        match run.iterate() {
            Ok(_) => finished += 1,
            Err(e) => break e,
        }
    };
    assert!(matches!(err, LoopError::Expert { .. }), "{err:?}");
    assert!(err.to_string().contains("expert process exited with status 1"), "{err}");
    assert_eq!(run.labelled().len(), 30, "all 30 answered queries are kept");
    assert_eq!(run.state().total_queries, 30);
    assert_eq!(run.state().iteration, finished);
}

#[test]
fn an_expert_answering_outside_the_action_space_is_reported() {
    let mut run = flaky_run(3, true);
    let err = run.iterate().unwrap_err();
    assert!(matches!(err, LoopError::BadLabel { .. }), "{err:?}");
    let msg = err.to_string();
    assert!(
        msg.contains("discrete action 9 is not in 0..4") && msg.contains("step 3"),
        "{msg}"
    );
    assert_eq!(run.labelled().len(), 3);
}

#[test]
fn a_selector_that_breaks_its_contract_is_caught() {
    let mut run = QeDagger::new(
        config_with_budget(5),
        1,
        PointMass::discrete(),
        PointMassExpert::Discrete,
        OffsetNearestNeighbour::default(),
        Duplicating,
    );
    run.iterate().unwrap(); // the expert drives iteration 1: nothing to select
    let err = run.iterate().unwrap_err().to_string();
    assert!(err.contains("`duplicating`") && err.contains("twice"), "{err}");
}

/// The nearest-neighbour learner, whose greedy action fails once it has data.
#[derive(Default)]
struct Diverged(OffsetNearestNeighbour);

impl il_core::Policy for Diverged {
    fn act(&mut self, _: &Observation) -> Result<Action, il_core::LearnerError> {
        Err(il_core::LearnerError::NotFinite("logit 2 is NaN".into()))
    }
}

impl Learner for Diverged {
    fn update(
        &mut self,
        data: &il_core::LabelledSet,
        rng: &mut SeededRng,
    ) -> Result<il_core::UpdateStats, il_core::LearnerError> {
        self.0.update(data, rng)
    }
}

#[test]
fn a_failing_learner_is_reported_with_its_context() {
    let mut run = QeDagger::new(
        config(),
        1,
        PointMass::discrete(),
        PointMassExpert::Discrete,
        Diverged::default(),
        Uniform,
    );
    let first = run.iterate().unwrap();
    let err = run.iterate().unwrap_err().to_string();
    assert!(
        err.contains("iteration 2, rollout episode 0, step 0") && err.contains("logit 2 is NaN"),
        "{err}"
    );
    assert_eq!(run.labelled().len() as u64, first.total_queries);
}
