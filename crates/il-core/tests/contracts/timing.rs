//! When the loop evaluates (iteration 1, every `eval_every`-th, the last) and on which seeds, and
//! what an iteration of several rollout episodes gathers and records.

use il_core::{BetaSchedule, Driver, LoopConfig, QeDagger, SeedStreams, Stream};

use crate::common::{Correct, CountingExpert, Kind, Still, Track, episode_length, params, step_reward, succeeds};

const MAX_LEN: u64 = 9;

fn config(iterations: usize, eval_every: usize, eval_episodes: usize) -> LoopConfig {
    LoopConfig {
        eval_every,
        eval_episodes,
        beta: BetaSchedule::Constant { beta: 0.25 },
        ..LoopConfig::qe_dagger(iterations, 2)
    }
}

/// The iterations whose records carry an evaluation, and the env's resets of each iteration.
fn evaluated(config: LoopConfig, seed: u64) -> (Vec<usize>, Vec<il_core::IterationRecord>, Vec<u64>) {
    let env = Track::new(MAX_LEN).with_success();
    let resets = env.resets.clone();
    let mut run = QeDagger::new(
        params(config),
        seed,
        env,
        CountingExpert::new(),
        Still::default(),
        Correct::new(Kind::FirstB),
    );
    let mut records = Vec::new();
    run.run(|r| records.push(r.clone())).unwrap();
    let at = records
        .iter()
        .filter(|r| {
            let all = [
                r.eval_mean_return.is_some(),
                r.eval_mean_length.is_some(),
                r.eval_success_rate.is_some(),
            ];
            assert!(all.iter().all(|&a| a == all[0]), "{r:?}");
            all[0]
        })
        .map(|r| r.iteration)
        .collect();
    let resets = resets.borrow().clone();
    (at, records, resets)
}

#[test]
fn evaluation_runs_at_iteration_1_every_k_and_the_last() {
    assert_eq!(evaluated(config(10, 3, 2), 1).0, vec![1, 3, 6, 9, 10]);
    assert_eq!(evaluated(config(9, 3, 2), 1).0, vec![1, 3, 6, 9]);
    assert_eq!(evaluated(config(5, 1, 1), 1).0, vec![1, 2, 3, 4, 5]);
    assert_eq!(evaluated(config(5, 20, 1), 1).0, vec![1, 5]);
    assert_eq!(evaluated(config(1, 4, 1), 1).0, vec![1]);
    assert_eq!(evaluated(config(7, 2, 0), 1).0, Vec::<usize>::new());
    // A run that stops at its query limit evaluates its last iteration, here not a multiple of 3.
    let mut c = config(10, 3, 1);
    c.beta = BetaSchedule::Constant { beta: 0.0 };
    c.max_queries = Some(7);
    let (at, records, _) = evaluated(c, 1);
    let last = records.last().unwrap().iteration;
    assert!(
        last < 10 && last % 3 != 0 && records.last().unwrap().total_queries >= 7,
        "{records:?}"
    );
    let mut want: Vec<usize> = (1..last).filter(|&i| i == 1 || i % 3 == 0).collect();
    want.push(last);
    assert_eq!(at, want);
}

#[test]
fn evaluation_episodes_use_the_evaluation_seeds_and_their_means_are_recorded() {
    let seed = 5;
    let streams = SeedStreams::new(seed);
    let (at, records, resets) = evaluated(config(4, 2, 3), seed);
    assert_eq!(at, vec![1, 2, 4]);
    // Each iteration resets for its rollout, then for each evaluation episode.
    let mut want = Vec::new();
    for i in 1..=4u64 {
        want.push(streams.seed(Stream::Rollout, i, 0));
        if at.contains(&(i as usize)) {
            want.extend((0..3).map(|ep| streams.seed(Stream::Evaluation, i, ep)));
        }
    }
    assert_eq!(resets, want);
    for r in records.iter().filter(|r| at.contains(&r.iteration)) {
        let seeds: Vec<u64> = (0..3)
            .map(|ep| streams.seed(Stream::Evaluation, r.iteration as u64, ep))
            .collect();
        let lengths: Vec<f64> = seeds.iter().map(|&s| episode_length(s, MAX_LEN) as f64).collect();
        let returns: f64 = seeds.iter().zip(&lengths).map(|(&s, l)| l * step_reward(s)).sum();
        let successes = seeds.iter().filter(|&&s| succeeds(s)).count() as f64;
        assert_eq!(r.eval_mean_return, Some(returns / 3.0), "{r:?}");
        assert_eq!(r.eval_mean_length, Some(lengths.iter().sum::<f64>() / 3.0), "{r:?}");
        assert_eq!(r.eval_success_rate, Some(successes / 3.0), "{r:?}");
    }
    // The seeds give both outcomes, so the success rate is not trivially 0 or 1 everywhere.
    let rates: Vec<f64> = records.iter().filter_map(|r| r.eval_success_rate).collect();
    assert!(rates.iter().any(|&x| x > 0.0 && x < 1.0), "{rates:?}");
}

#[test]
fn an_env_without_a_success_flag_records_no_success_rate() {
    let mut run = QeDagger::new(
        params(config(2, 1, 2)),
        3,
        Track::new(MAX_LEN),
        CountingExpert::new(),
        Still::default(),
        Correct::new(Kind::FirstB),
    );
    let r = run.iterate().unwrap();
    assert!(r.eval_mean_return.is_some());
    assert_eq!((r.eval_success_rate, r.train_success), (None, None));
    let summary = run.evaluate(7).unwrap();
    assert_eq!(summary.success_rate, None);
}

#[test]
fn several_episodes_per_iteration_gather_one_pool_of_all_of_them() {
    let episodes = 4;
    for seed in 0..10 {
        let c = LoopConfig {
            episodes_per_iteration: episodes,
            ..config(3, 1, 0)
        };
        let beta = c.beta.clone();
        let selector = Correct::new(Kind::Everything);
        let pools = selector.pools.clone();
        let mut run = QeDagger::new(
            params(c),
            seed,
            Track::new(MAX_LEN).with_success(),
            CountingExpert::new(),
            Still::default(),
            selector,
        );
        let mut records = Vec::new();
        run.run(|r| records.push(r.clone())).unwrap();
        let streams = SeedStreams::new(seed);
        // A pool is only selected from when it holds a learner-driven state.
        let mut pools = pools.borrow().clone().into_iter();
        for r in &records {
            let i = r.iteration as u64;
            let seeds: Vec<u64> = (0..episodes as u64)
                .map(|ep| streams.seed(Stream::Rollout, i, ep))
                .collect();
            let lengths: Vec<usize> = seeds.iter().map(|&s| episode_length(s, MAX_LEN)).collect();
            let mut want = Vec::new();
            for (ep, &len) in lengths.iter().enumerate() {
                let mut coin = streams.rng(Stream::Mixing, i, ep as u64);
                for step in 0..len {
                    let expert = il_core::rand::RngExt::random::<f64>(&mut coin) < beta.beta(r.iteration);
                    want.push((ep, step, if expert { Driver::Expert } else { Driver::Learner }));
                }
            }
            if want.iter().any(|w| w.2 == Driver::Learner) {
                assert_eq!(pools.next().unwrap(), want, "seed {seed}, iteration {i}");
            }
            let returns: f64 = seeds
                .iter()
                .zip(&lengths)
                .map(|(&s, &l)| l as f64 * step_reward(s))
                .sum();
            let successes = seeds.iter().filter(|&&s| succeeds(s)).count() as f64;
            assert_eq!(r.train_steps, lengths.iter().sum::<usize>());
            assert_eq!(r.train_return, returns / episodes as f64);
            assert_eq!(r.train_success, Some(successes / episodes as f64));
            assert_eq!(
                r.queries as usize,
                want.len(),
                "everything is labelled, by either driver"
            );
        }
        assert!(pools.next().is_none());
    }
}

/// A learner that counts its roll-out actions (`act`) and its evaluation actions (`act_eval`).
#[derive(Default)]
struct TwoRules {
    acts: std::rc::Rc<std::cell::Cell<usize>>,
    eval_acts: std::rc::Rc<std::cell::Cell<usize>>,
}

impl il_core::Policy for TwoRules {
    fn act(&mut self, _: &il_core::Observation) -> Result<il_core::Action, il_core::LearnerError> {
        self.acts.set(self.acts.get() + 1);
        Ok(il_core::Action::Discrete(0))
    }
}

impl il_core::Learner for TwoRules {
    fn update(
        &mut self,
        _: &il_core::LabelledSet,
        _: &mut il_core::SeededRng,
    ) -> Result<il_core::UpdateStats, il_core::LearnerError> {
        Ok(il_core::UpdateStats::default())
    }

    fn act_eval(&mut self, _: &il_core::Observation) -> Result<il_core::Action, il_core::LearnerError> {
        self.eval_acts.set(self.eval_acts.get() + 1);
        Ok(il_core::Action::Discrete(0))
    }
}

/// An env that fails if it is ever used.
struct Unused(il_core::Space);

impl Default for Unused {
    fn default() -> Self {
        Unused(il_core::Space::discrete(1).unwrap())
    }
}

impl il_core::Env for Unused {
    fn observation_space(&self) -> &il_core::Space {
        &self.0
    }
    fn action_space(&self) -> &il_core::Space {
        &self.0
    }
    fn reset(&mut self, _: u64) -> Result<il_core::Reset, il_core::EnvError> {
        Err(il_core::EnvError::Other("the evaluation env was used".into()))
    }
    fn step(&mut self, _: &il_core::Action) -> Result<il_core::Step, il_core::EnvError> {
        Err(il_core::EnvError::Other("the evaluation env was used".into()))
    }
}

#[test]
fn roll_outs_act_by_the_roll_out_rule_and_evaluations_by_the_evaluation_rule() {
    let learner = TwoRules::default();
    let (acts, eval_acts) = (learner.acts.clone(), learner.eval_acts.clone());
    let mut c = config(6, 2, 3);
    c.beta = BetaSchedule::Constant { beta: 0.0 };
    let mut run = QeDagger::new(
        params(c),
        3,
        Track::new(MAX_LEN),
        CountingExpert::new(),
        learner,
        Correct::new(Kind::FirstB),
    )
    // A learner without `eval_policy` evaluates on the loop's thread, whatever envs are offered.
    .with_eval_envs(vec![Box::new(Unused::default())]);
    let mut records = Vec::new();
    run.run(|r| records.push(r.clone())).unwrap();
    let rolled: usize = records.iter().map(|r| r.train_steps).sum();
    let evaluated: f64 = records.iter().filter_map(|r| r.eval_mean_length).map(|l| 3.0 * l).sum();
    assert!(rolled > 0 && evaluated > 0.0);
    assert_eq!(
        acts.get(),
        rolled,
        "every learner-driven roll-out step, and only those, calls act"
    );
    assert_eq!(
        eval_acts.get() as f64,
        evaluated,
        "every evaluation step calls act_eval"
    );
}
