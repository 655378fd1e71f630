//! A query-counting wrapper: the number of expert calls is measured, not inferred.

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

use il_core::{Action, Expert, ExpertError, Query};

/// A shared handle on the counts of a [`Counting`] expert, readable after the expert has been
/// moved into a loop or a thread.
#[derive(Clone, Debug, Default)]
pub struct QueryCounter {
    answered: Arc<AtomicU64>,
    failed: Arc<AtomicU64>,
}

impl QueryCounter {
    /// Queries the expert answered with a label.
    pub fn answered(&self) -> u64 {
        self.answered.load(Ordering::Relaxed)
    }

    /// Queries that ended in an error (not labels, so not counted as answered).
    pub fn failed(&self) -> u64 {
        self.failed.load(Ordering::Relaxed)
    }
}

/// Wraps an expert and counts its calls: only answered queries count as labels.
#[derive(Debug)]
pub struct Counting<X> {
    inner: X,
    counter: QueryCounter,
}

impl<X: Expert> Counting<X> {
    /// Starts counting the queries of `inner` from zero.
    pub fn new(inner: X) -> Self {
        Counting {
            inner,
            counter: QueryCounter::default(),
        }
    }

    /// A handle on the counts.
    pub fn counter(&self) -> QueryCounter {
        self.counter.clone()
    }

    /// Queries answered so far.
    pub fn answered(&self) -> u64 {
        self.counter.answered()
    }

    /// The wrapped expert.
    pub fn inner(&self) -> &X {
        &self.inner
    }

    /// Unwraps the expert.
    pub fn into_inner(self) -> X {
        self.inner
    }
}

impl<X: Expert> Expert for Counting<X> {
    fn label(&mut self, query: Query<'_>) -> Result<Action, ExpertError> {
        let out = self.inner.label(query);
        let slot = if out.is_ok() {
            &self.counter.answered
        } else {
            &self.counter.failed
        };
        slot.fetch_add(1, Ordering::Relaxed);
        out
    }

    fn label_batch(&mut self, queries: &[Query<'_>], actions: &mut Vec<Action>) -> Result<(), ExpertError> {
        let before = actions.len();
        let out = self.inner.label_batch(queries, actions);
        let answered = (actions.len() - before) as u64;
        self.counter.answered.fetch_add(answered, Ordering::Relaxed);
        if out.is_err() {
            self.counter.failed.fetch_add(1, Ordering::Relaxed);
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use il_core::Observation;

    /// Answers every other query.
    struct Flaky(u32);

    impl Expert for Flaky {
        fn label(&mut self, _: Query<'_>) -> Result<Action, ExpertError> {
            self.0 += 1;
            if self.0.is_multiple_of(2) {
                Err(ExpertError::new("flaky"))
            } else {
                Ok(Action::Discrete(1))
            }
        }
    }

    #[test]
    fn only_answered_queries_count() {
        let obs = Observation::vector(vec![0.0]);
        let mut expert = Counting::new(Flaky(0));
        let counter = expert.counter();
        let results: Vec<bool> = (0..7)
            .map(|_| {
                expert
                    .label(Query {
                        obs: &obs,
                        expert_obs: &obs,
                    })
                    .is_ok()
            })
            .collect();
        assert_eq!(results.iter().filter(|&&ok| ok).count(), 4);
        assert_eq!(counter.answered(), 4);
        assert_eq!(counter.failed(), 3);
        assert_eq!(expert.answered(), 4);
    }

    #[test]
    fn counts_through_a_boxed_expert_moved_into_a_loop() {
        let mut env = il_envs::PointMass::discrete();
        let counting = Counting::new(il_envs::PointMassExpert::Discrete);
        let counter = counting.counter();
        let mut boxed: il_envs::BoxedExpert = Box::new(counting);
        let ep = il_core::run_episode(&mut env, 4, il_core::EpisodeLimits::default(), "count", |v| {
            Ok(boxed.label(v.query()).unwrap())
        })
        .unwrap();
        assert_eq!(counter.answered(), ep.length as u64);
    }
}
