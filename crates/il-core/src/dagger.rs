//! The loop of Algorithm 2: roll out the mixed policy, select, label, update, evaluate, record.

use std::collections::HashSet;
use std::time::Instant;

use rand::RngExt;
use serde::{Deserialize, Serialize};

use crate::config::LoopParams;
use crate::data::{Driver, LabelledSet, Pool, PoolEntry};
use crate::env::Env;
use crate::error::{ExpertError, LearnerError, LoopError};
use crate::expert::{Expert, Query};
use crate::learner::{Learner, Policy};
use crate::obs::Observation;
use crate::record::IterationRecord;
use crate::rollout::{Episode, EpisodeLimits, StepView, run_episode};
use crate::seeds::{SeedStreams, Stream};
use crate::select::{Selection, Selector};
use crate::space::Action;

/// Counters of a run, enough (with the labelled set and the learner's parameters) to resume it
/// after the last finished iteration.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct LoopState {
    /// Iterations finished.
    pub iteration: usize,
    /// Expert queries made so far.
    pub total_queries: u64,
    /// Wall seconds spent so far.
    pub elapsed_seconds: f64,
}

/// Mean results of held-out evaluation episodes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EvalSummary {
    /// Mean return.
    pub mean_return: f64,
    /// Share of successful episodes, for envs with a success flag.
    pub success_rate: Option<f64>,
    /// Mean episode length.
    pub mean_length: f64,
}

/// A DAgger / QE-DAgger run: one env, one expert, one learner, one selector.
///
/// Classic DAgger is this loop with a selector that labels everything (il-select's `All`).
/// Every random draw comes from the run's seed through [`SeedStreams`], so the same seed and
/// config give the same records (but for wall time).
pub struct QeDagger<E, X, L, S> {
    params: LoopParams,
    seeds: SeedStreams,
    env: E,
    expert: X,
    learner: L,
    selector: S,
    labelled: LabelledSet,
    state: LoopState,
    clock: Instant,
    /// Extra environments for evaluation episodes in parallel (see `with_eval_envs`).
    eval_envs: Vec<Box<dyn Env + Send>>,
}

impl<E: Env, X: Expert, L: Learner, S: Selector> QeDagger<E, X, L, S> {
    /// A new run with an empty labelled set.
    pub fn new(params: LoopParams, seed: u64, env: E, expert: X, learner: L, selector: S) -> Self {
        QeDagger {
            params,
            seeds: SeedStreams::new(seed),
            env,
            expert,
            learner,
            selector,
            labelled: LabelledSet::new(),
            state: LoopState::default(),
            clock: Instant::now(),
            eval_envs: Vec::new(),
        }
    }

    /// Extra environments on which evaluation episodes run in parallel threads, one thread each
    /// beside the loop's own, when the learner offers an [`Learner::eval_policy`] (otherwise they
    /// are not used). Each must be the loop's env built the same way: the records are then those
    /// of a sequential run, bit for bit.
    pub fn with_eval_envs(mut self, envs: Vec<Box<dyn Env + Send>>) -> Self {
        self.eval_envs = envs;
        self
    }

    /// Continues a run from a checkpoint: its counters and labelled set (labels of iterations
    /// after `state.iteration` are dropped). The learner must already hold the parameters it had
    /// after that iteration. The next iteration then draws exactly what it would have drawn in
    /// an uninterrupted run.
    pub fn resume(mut self, state: LoopState, mut labelled: LabelledSet) -> Self {
        labelled.truncate_to_iteration(state.iteration);
        self.labelled = labelled;
        self.state = state;
        self.clock = Instant::now();
        self
    }

    /// The labelled set, including labels of an iteration that failed midway.
    pub fn labelled(&self) -> &LabelledSet {
        &self.labelled
    }

    /// The run's counters.
    pub fn state(&self) -> LoopState {
        LoopState {
            elapsed_seconds: self.elapsed(),
            ..self.state
        }
    }

    /// The learner.
    pub fn learner(&self) -> &L {
        &self.learner
    }

    /// The learner, mutably (to save it, say).
    pub fn learner_mut(&mut self) -> &mut L {
        &mut self.learner
    }

    /// The expert.
    pub fn expert(&self) -> &X {
        &self.expert
    }

    /// The environment.
    pub fn env(&self) -> &E {
        &self.env
    }

    /// The run's parameters.
    pub fn params(&self) -> &LoopParams {
        &self.params
    }

    /// Gives back the parts.
    pub fn into_parts(self) -> (E, X, L, S, LabelledSet) {
        (self.env, self.expert, self.learner, self.selector, self.labelled)
    }

    /// Whether the run reached its iteration or query limit.
    pub fn is_finished(&self) -> bool {
        self.state.iteration >= self.params.iterations
            || self.params.max_queries.is_some_and(|m| self.state.total_queries >= m)
    }

    /// Runs the remaining iterations, calling `on_record` after each.
    pub fn run(&mut self, mut on_record: impl FnMut(&IterationRecord)) -> Result<(), LoopError> {
        while !self.is_finished() {
            let record = self.iterate()?;
            on_record(&record);
        }
        Ok(())
    }

    fn elapsed(&self) -> f64 {
        self.state.elapsed_seconds + self.clock.elapsed().as_secs_f64()
    }

    fn limits(&self) -> EpisodeLimits {
        EpisodeLimits {
            success_hold: self.params.success_hold,
            max_steps: self.params.max_episode_steps,
        }
    }

    /// Runs one iteration of Algorithm 2 and returns its record.
    ///
    /// On an error the iteration is not counted as finished, but every label gathered before the
    /// error stays in the labelled set and in the query count.
    pub fn iterate(&mut self) -> Result<IterationRecord, LoopError> {
        let i = self.state.iteration + 1;
        let it = i as u64;
        let beta = self.params.beta.beta(i);
        let budget = self.params.budget.budget(i);
        let queries_before = self.state.total_queries;

        // 1. Roll out pi_i = beta * expert + (1 - beta) * learner. Expert-driven steps are queries
        //    and are labelled at once; learner-driven steps wait in the pool.
        let action_space = self.env.action_space().clone();
        let mut pool = Pool::new();
        let mut returns = 0.0;
        let mut steps = 0;
        let mut successes = Vec::new();
        for ep in 0..self.params.episodes_per_iteration {
            let seed = self.seeds.seed(Stream::Rollout, it, ep as u64);
            let mut coin = self.seeds.rng(Stream::Mixing, it, ep as u64);
            let context = format!("iteration {i}, rollout episode {ep}");
            let limits = self.limits();
            let (expert, learner, labelled, state) =
                (&mut self.expert, &mut self.learner, &mut self.labelled, &mut self.state);
            let episode = run_episode(&mut self.env, seed, limits, &context, |view: StepView<'_>| {
                let driver = if coin.random::<f64>() < beta {
                    Driver::Expert
                } else {
                    Driver::Learner
                };
                let at = || format!("{context}, step {}", view.step);
                pool.push(PoolEntry {
                    obs: view.obs.clone(),
                    expert_obs: view.expert_obs.clone(),
                    driver,
                    episode: ep,
                    step: view.step,
                });
                if driver == Driver::Expert {
                    let action = expert
                        .label(view.query())
                        .map_err(|source| LoopError::Expert { context: at(), source })?;
                    state.total_queries += 1;
                    action_space
                        .check_action(&action)
                        .map_err(|source| LoopError::BadLabel { context: at(), source })?;
                    labelled.push(view.obs.clone(), action.clone(), Driver::Expert, i);
                    Ok(action)
                } else {
                    learner
                        .act(view.obs)
                        .map_err(|source| LoopError::Learner { context: at(), source })
                }
            })?;
            returns += episode.total_reward;
            steps += episode.length;
            successes.extend(episode.success);
        }
        // 2. Select B_i learner-driven states and label them.
        let selection = if pool.learner_indices().is_empty() {
            Selection::default()
        } else {
            let mut rng = self.seeds.rng(Stream::Selection, it, 0);
            let selection = self
                .selector
                .select(&pool, &mut self.learner, budget, &mut rng)
                .map_err(|source| LoopError::Select { iteration: i, source })?;
            self.check_selection(&pool, &selection, budget, i)?;
            selection
        };
        // One batch: an expert that answers faster in batches may (Expert::label_batch).
        let queries: Vec<Query<'_>> = selection
            .picks
            .iter()
            .map(|pick| pool.entries()[pick.index].query())
            .collect();
        let mut actions = Vec::with_capacity(queries.len());
        let labelled = if queries.is_empty() {
            Ok(())
        } else {
            self.expert.label_batch(&queries, &mut actions)
        };
        let context = |k: usize| {
            let pick = &selection.picks[k];
            let entry = &pool.entries()[pick.index];
            format!(
                "iteration {i}, labelling pool state {} (episode {}, step {})",
                pick.index, entry.episode, entry.step
            )
        };
        let answered = actions.len();
        if labelled.is_ok() && answered != queries.len() {
            return Err(LoopError::Expert {
                context: format!("iteration {i}, labelling {} pool states in one batch", queries.len()),
                source: ExpertError::new(format!(
                    "the expert gave {answered} actions for {} states",
                    queries.len()
                )),
            });
        }
        // Every answer is a query; the valid ones (all those before an expert error) are kept,
        // and the first answer outside the action space is the error.
        let mut first_bad = None;
        for (k, action) in actions.into_iter().take(queries.len()).enumerate() {
            self.state.total_queries += 1;
            match action_space.check_action(&action) {
                Ok(()) => {
                    let entry = &pool.entries()[selection.picks[k].index];
                    self.labelled.push(entry.obs.clone(), action, Driver::Learner, i);
                }
                Err(source) => {
                    first_bad.get_or_insert((k, source));
                }
            }
        }
        if let Some((k, source)) = first_bad {
            return Err(LoopError::BadLabel {
                context: context(k),
                source,
            });
        }
        if let Err(source) = labelled {
            return Err(LoopError::Expert {
                context: context(answered.min(queries.len() - 1)),
                source,
            });
        }
        let queries = self.state.total_queries - queries_before;

        // 3. Train pi_{i+1} on the aggregated set.
        let mut train_loss = None;
        let mut dropout_rates = Vec::new();
        if queries > 0 {
            let mut rng = self.seeds.rng(Stream::Training, it, 0);
            let stats = self
                .learner
                .update(&self.labelled, &mut rng)
                .map_err(|source| LoopError::Learner {
                    context: format!("iteration {i}, update"),
                    source,
                })?;
            train_loss = stats.loss;
            dropout_rates = stats.dropout_rates;
        }

        // 4. Evaluate the greedy learner on held-out seeds.
        self.state.iteration = i;
        let last = self.is_finished();
        let eval = if self.params.eval_episodes > 0 && (i == 1 || last || i.is_multiple_of(self.params.eval_every)) {
            Some(self.evaluate(i)?)
        } else {
            None
        };

        let n = self.params.episodes_per_iteration as f64;
        Ok(IterationRecord {
            iteration: i,
            total_queries: self.state.total_queries,
            queries,
            labelled: self.labelled.len(),
            beta,
            budget,
            train_return: returns / n,
            train_steps: steps,
            train_success: (!successes.is_empty())
                .then(|| successes.iter().filter(|&&s| s).count() as f64 / successes.len() as f64),
            eval_mean_return: eval.map(|e| e.mean_return),
            eval_success_rate: eval.and_then(|e| e.success_rate),
            eval_mean_length: eval.map(|e| e.mean_length),
            mean_utility: selection.mean_utility(),
            train_loss,
            dropout_rates,
            wall_seconds: self.elapsed(),
        })
    }

    /// Evaluates the greedy learner for the configured number of episodes, on the seeds of
    /// iteration `iteration` of the evaluation stream (in parallel where `with_eval_envs` gave
    /// environments and the learner an [`Learner::eval_policy`]; the numbers are the same).
    pub fn evaluate(&mut self, iteration: usize) -> Result<EvalSummary, LoopError> {
        let n = self.params.eval_episodes;
        let seeds: Vec<u64> = (0..n)
            .map(|ep| self.seeds.seed(Stream::Evaluation, iteration as u64, ep as u64))
            .collect();
        let limits = self.limits();
        let context = |ep: usize| format!("iteration {iteration}, evaluation episode {ep}");
        let workers = (1 + self.eval_envs.len()).min(n);
        let policies: Option<Vec<Box<dyn Policy + Send>>> = if workers > 1 {
            (0..workers).map(|_| self.learner.eval_policy()).collect()
        } else {
            None
        };
        let episodes: Vec<Result<Episode, LoopError>> = match policies {
            Some(policies) => {
                let main_env: &mut dyn Env = &mut self.env;
                let envs = &mut self.eval_envs[..workers - 1];
                parallel_episodes(main_env, envs, policies, &seeds, limits, &context)
            }
            None => {
                let mut out = Vec::with_capacity(n);
                for (ep, &seed) in seeds.iter().enumerate() {
                    let learner = &mut self.learner;
                    let episode = eval_episode(&mut self.env, seed, limits, &context(ep), &mut |obs| {
                        learner.act_eval(obs)
                    });
                    let failed = episode.is_err();
                    out.push(episode);
                    if failed {
                        break;
                    }
                }
                out
            }
        };
        let (mut total, mut length, mut successes, mut flagged) = (0.0, 0, 0, 0);
        // In episode order, so the sums are those of a sequential evaluation, bit for bit.
        for episode in episodes {
            let episode = episode?;
            total += episode.total_reward;
            length += episode.length;
            if let Some(s) = episode.success {
                flagged += 1;
                successes += usize::from(s);
            }
        }
        let n = n.max(1) as f64;
        Ok(EvalSummary {
            mean_return: total / n,
            success_rate: (flagged > 0).then(|| successes as f64 / flagged as f64),
            mean_length: length as f64 / n,
        })
    }

    fn check_selection(
        &self,
        pool: &Pool,
        selection: &Selection,
        budget: usize,
        iteration: usize,
    ) -> Result<(), LoopError> {
        let fail = |reason: String| LoopError::BadSelection {
            selector: self.selector.name().to_string(),
            iteration,
            reason,
        };
        if !self.selector.labels_everything() && selection.picks.len() > budget {
            return Err(fail(format!(
                "picked {} states with a budget of {budget}",
                selection.picks.len()
            )));
        }
        let mut seen = HashSet::new();
        for pick in &selection.picks {
            match pool.get(pick.index) {
                None => return Err(fail(format!("picked index {} of a pool of {}", pick.index, pool.len()))),
                Some(e) if e.driver != Driver::Learner => {
                    return Err(fail(format!("picked expert-driven state {}", pick.index)));
                }
                Some(_) => {}
            }
            if !seen.insert(pick.index) {
                return Err(fail(format!("picked state {} twice", pick.index)));
            }
            if pick.utility.is_some_and(|u| u.is_nan()) {
                return Err(fail(format!("gave state {} a NaN utility", pick.index)));
            }
        }
        // The picks are distinct learner-driven states (checked above), so counting them says
        // whether all candidates were picked where the contract asks for all of them.
        let candidates = pool.learner_indices().len();
        let picked = selection.picks.len();
        if self.selector.labels_everything() && picked < candidates {
            return Err(fail(format!(
                "labels everything but picked {picked} of the {candidates} learner-driven states"
            )));
        }
        if candidates <= budget && picked < candidates {
            return Err(fail(format!(
                "picked {picked} of the {candidates} learner-driven states; with no more of them than \
                 the budget of {budget}, it must pick all"
            )));
        }
        Ok(())
    }
}

/// One evaluation episode from `env.reset(seed)`, acting by `act` (the learner's evaluation rule,
/// or a copy of it); `context` names it in errors.
fn eval_episode(
    env: &mut dyn Env,
    seed: u64,
    limits: EpisodeLimits,
    context: &str,
    act: &mut dyn FnMut(&Observation) -> Result<Action, LearnerError>,
) -> Result<Episode, LoopError> {
    run_episode(env, seed, limits, context, |view| {
        act(view.obs).map_err(|source| LoopError::Learner {
            context: format!("{context}, step {}", view.step),
            source,
        })
    })
}

/// Plays episode `ep` of `seeds` on worker `ep % workers`: worker 0 on `main_env` in this thread,
/// worker `w` on `envs[w - 1]` in a thread of its own, each with its own policy. The results come
/// back in episode order.
fn parallel_episodes(
    main_env: &mut dyn Env,
    envs: &mut [Box<dyn Env + Send>],
    mut policies: Vec<Box<dyn Policy + Send>>,
    seeds: &[u64],
    limits: EpisodeLimits,
    context: &(dyn Fn(usize) -> String + Sync),
) -> Vec<Result<Episode, LoopError>> {
    let workers = policies.len();
    let play = |env: &mut dyn Env, policy: &mut Box<dyn Policy + Send>, w: usize| {
        (w..seeds.len())
            .step_by(workers)
            .map(|ep| {
                let episode = eval_episode(env, seeds[ep], limits, &context(ep), &mut |obs| policy.act(obs));
                (ep, episode)
            })
            .collect::<Vec<_>>()
    };
    let mut first = policies.remove(0);
    let mut played: Vec<(usize, Result<Episode, LoopError>)> = std::thread::scope(|scope| {
        let handles: Vec<_> = envs
            .iter_mut()
            .zip(policies.iter_mut())
            .enumerate()
            .map(|(i, (env, policy))| {
                let play = &play;
                scope.spawn(move || play(env.as_mut(), policy, i + 1))
            })
            .collect();
        let mut all = play(main_env, &mut first, 0);
        for h in handles {
            all.extend(h.join().unwrap_or_else(|p| std::panic::resume_unwind(p)));
        }
        all
    });
    played.sort_by_key(|(ep, _)| *ep);
    played.into_iter().map(|(_, e)| e).collect()
}
