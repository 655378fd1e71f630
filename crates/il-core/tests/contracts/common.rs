//! Test parts whose behaviour is known exactly: an env whose episode length, reward and success
//! follow from the reset seed, an expert that counts its calls, a learner that counts its
//! updates, correct selectors of several kinds, and a random generator of loop configs.

use std::cell::{Cell, RefCell};
use std::rc::Rc;

use il_core::rand::RngExt;
use il_core::{
    Action, BetaSchedule, BudgetSchedule, Check, Driver, Env, EnvError, Expert, ExpertError, LabelledSet, Learner,
    LearnerError, LoopConfig, LoopParams, Observation, Pick, Policy, Pool, Reset, SeedStreams, SeededRng, SelectError,
    Selection, Selector, Space, Step, Stream, UpdateStats,
};

/// The length of a [`Track`] episode from `seed`: 1 to `max_len` steps.
pub fn episode_length(seed: u64, max_len: u64) -> usize {
    1 + (seed % max_len) as usize
}

/// The reward of every step of a [`Track`] episode from `seed`: 1, 2, 3 or 4.
pub fn step_reward(seed: u64) -> f64 {
    1.0 + (seed % 4) as f64
}

/// Whether a [`Track`] episode from `seed` ends in success (when it runs to its end).
pub fn succeeds(seed: u64) -> bool {
    seed.is_multiple_of(2)
}

/// An env whose episodes last [`episode_length`] steps whatever the actions, reward
/// [`step_reward`] per step, and (with `with_success`) flag success at the last step when
/// [`succeeds`]. Observations are `[seed % 1000, step]`; every reset seed is logged.
pub struct Track {
    obs_space: Space,
    act_space: Space,
    max_len: u64,
    with_success: bool,
    seed: u64,
    len: usize,
    t: usize,
    /// Seeds of every reset, in order.
    pub resets: Rc<RefCell<Vec<u64>>>,
}

impl Track {
    /// Episodes of 1 to `max_len` steps, without a success flag.
    pub fn new(max_len: u64) -> Self {
        Track {
            obs_space: Space::unbounded(vec![2]).unwrap(),
            act_space: Space::discrete(3).unwrap(),
            max_len,
            with_success: false,
            seed: 0,
            len: 0,
            t: 0,
            resets: Rc::default(),
        }
    }

    /// The same env with a success flag.
    pub fn with_success(mut self) -> Self {
        self.with_success = true;
        self
    }

    fn obs(&self) -> Observation {
        Observation::vector(vec![(self.seed % 1000) as f32, self.t as f32])
    }
}

impl Env for Track {
    fn observation_space(&self) -> &Space {
        &self.obs_space
    }
    fn action_space(&self) -> &Space {
        &self.act_space
    }
    fn reset(&mut self, seed: u64) -> Result<Reset, EnvError> {
        self.resets.borrow_mut().push(seed);
        self.seed = seed;
        self.len = episode_length(seed, self.max_len);
        self.t = 0;
        Ok(Reset::new(self.obs()))
    }
    fn step(&mut self, _: &Action) -> Result<Step, EnvError> {
        self.t += 1;
        let done = self.t >= self.len;
        let step = Step::new(self.obs(), step_reward(self.seed), done, false);
        Ok(if self.with_success {
            step.with_success(done && succeeds(self.seed))
        } else {
            step
        })
    }
}

/// An expert that answers `step % 3` and counts its calls in a shared cell; with `bad_at`, its
/// call of that number (from 1) answers `bad` instead.
pub struct CountingExpert {
    /// Calls so far.
    pub calls: Rc<Cell<u64>>,
    /// The call that gets the bad answer.
    pub bad_at: Option<u64>,
    /// The bad answer: an action outside the space, or an error.
    pub bad: Result<Action, String>,
}

impl CountingExpert {
    /// An expert that always answers well.
    pub fn new() -> Self {
        CountingExpert {
            calls: Rc::default(),
            bad_at: None,
            bad: Ok(Action::Discrete(0)),
        }
    }

    /// An expert whose call number `at` answers `bad`.
    pub fn failing_at(at: u64, bad: Result<Action, String>) -> Self {
        CountingExpert {
            bad_at: Some(at),
            bad,
            ..Self::new()
        }
    }
}

impl Expert for CountingExpert {
    fn label(&mut self, q: il_core::Query<'_>) -> Result<Action, ExpertError> {
        self.calls.set(self.calls.get() + 1);
        if self.bad_at == Some(self.calls.get()) {
            return self.bad.clone().map_err(ExpertError::new);
        }
        Ok(Action::Discrete(q.expert_obs.as_slice().unwrap()[1] as usize % 3))
    }
}

/// A learner that always acts 0 and counts its updates.
#[derive(Default)]
pub struct Still {
    /// Updates so far.
    pub updates: Rc<Cell<usize>>,
}

impl Policy for Still {
    fn act(&mut self, _: &Observation) -> Result<Action, LearnerError> {
        Ok(Action::Discrete(0))
    }
}

impl Learner for Still {
    fn update(&mut self, _: &LabelledSet, _: &mut SeededRng) -> Result<UpdateStats, LearnerError> {
        self.updates.set(self.updates.get() + 1);
        Ok(UpdateStats {
            loss: Some(0.5),
            steps: 1,
            dropout_rates: Vec::new(),
        })
    }
}

/// The kinds of correct selector the counting tests run.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// The first B learner-driven states.
    FirstB,
    /// The last B, latest first.
    LastB,
    /// B drawn from the selection stream.
    RandomB,
    /// Every learner-driven state, whatever the budget.
    Everything,
}

/// A pool as (episode, step, driver) of each entry.
pub type PoolLog = Vec<(usize, usize, Driver)>;

/// A correct selector of the given kind, whose every pool it logs as a [`PoolLog`].
pub struct Correct {
    /// What it does.
    pub kind: Kind,
    /// The pools it was given.
    pub pools: Rc<RefCell<Vec<PoolLog>>>,
}

impl Correct {
    /// A selector of `kind`.
    pub fn new(kind: Kind) -> Self {
        Correct {
            kind,
            pools: Rc::default(),
        }
    }
}

impl Selector for Correct {
    fn name(&self) -> &str {
        "correct"
    }

    fn select(
        &mut self,
        pool: &Pool,
        _: &mut dyn Learner,
        budget: usize,
        rng: &mut SeededRng,
    ) -> Result<Selection, SelectError> {
        self.pools
            .borrow_mut()
            .push(pool.entries().iter().map(|e| (e.episode, e.step, e.driver)).collect());
        let mut states = pool.learner_indices();
        let take = budget.min(states.len());
        let chosen: Vec<usize> = match self.kind {
            Kind::FirstB => states[..take].to_vec(),
            Kind::LastB => states.iter().rev().take(take).copied().collect(),
            Kind::RandomB => {
                for k in 0..take {
                    let j = rng.random_range(k..states.len());
                    states.swap(k, j);
                }
                states[..take].to_vec()
            }
            Kind::Everything => states,
        };
        Ok(Selection {
            picks: chosen.into_iter().map(|index| Pick { index, utility: None }).collect(),
        })
    }

    fn labels_everything(&self) -> bool {
        self.kind == Kind::Everything
    }
}

/// A checked config, panicking on a bad one.
pub fn params(config: LoopConfig) -> LoopParams {
    config.check().unwrap()
}

/// One random loop config and the env's longest episode, from `rng`.
pub fn random_case(rng: &mut SeededRng) -> (LoopConfig, u64) {
    fn prob(rng: &mut SeededRng) -> f64 {
        match rng.random_range(0..4) {
            0 => 0.0,
            1 => 1.0,
            _ => rng.random::<f64>(),
        }
    }
    let beta = match rng.random_range(0..4) {
        0 => BetaSchedule::ExpertFirst,
        1 => BetaSchedule::Constant { beta: prob(rng) },
        2 => BetaSchedule::Linear {
            start: prob(rng),
            end: prob(rng),
            iterations: 2 + rng.random_range(0..5),
        },
        _ => BetaSchedule::Exponential { p: prob(rng) },
    };
    let budget = if rng.random::<bool>() {
        BudgetSchedule::Constant {
            per_iteration: rng.random_range(1..7),
        }
    } else {
        BudgetSchedule::LinearRamp {
            start: rng.random_range(1..5),
            end: rng.random_range(1..9),
            iterations: rng.random_range(2..6),
        }
    };
    let config = LoopConfig {
        iterations: rng.random_range(1..7),
        max_queries: rng.random::<bool>().then(|| rng.random_range(1..40)),
        episodes_per_iteration: rng.random_range(1..4),
        beta,
        budget,
        eval_episodes: rng.random_range(0..3),
        eval_every: rng.random_range(1..4),
        success_hold: None,
        max_episode_steps: rng.random::<bool>().then(|| rng.random_range(1..9)),
    };
    (config, rng.random_range(1..13))
}

/// What the loop must count in one iteration, from the seeds alone: expert-driven steps, and
/// learner-driven states.
pub struct Expected {
    /// Steps the expert drove (each a query).
    pub expert_steps: u64,
    /// Steps the learner drove (the selector's candidates).
    pub learner_states: u64,
    /// All steps.
    pub steps: usize,
    /// Who drove at each pool state, in pool order.
    pub drivers: Vec<Driver>,
}

impl Expected {
    /// The pool index of the first state `driver` drove.
    pub fn first(&self, driver: Driver) -> usize {
        self.drivers.iter().position(|&d| d == driver).unwrap()
    }
}

/// Replays iteration `i`'s draws of a run with `seed`: the env seed and the mixing coins of each
/// rollout episode, on a [`Track`] of episodes up to `max_len` long.
pub fn expected(config: &LoopConfig, seed: u64, i: usize, max_len: u64) -> Expected {
    let streams = SeedStreams::new(seed);
    let beta = config.beta.beta(i);
    let mut e = Expected {
        expert_steps: 0,
        learner_states: 0,
        steps: 0,
        drivers: Vec::new(),
    };
    for ep in 0..config.episodes_per_iteration as u64 {
        let env_seed = streams.seed(Stream::Rollout, i as u64, ep);
        let mut len = episode_length(env_seed, max_len);
        if let Some(cap) = config.max_episode_steps {
            len = len.min(cap);
        }
        let mut coin = streams.rng(Stream::Mixing, i as u64, ep);
        for _ in 0..len {
            if coin.random::<f64>() < beta {
                e.expert_steps += 1;
                e.drivers.push(Driver::Expert);
            } else {
                e.learner_states += 1;
                e.drivers.push(Driver::Learner);
            }
        }
        e.steps += len;
    }
    e
}
