//! The adapters every utility selector goes through (`TopB`, `select_top`, `committee_for`,
//! boxed utilities, `Scored`), with test utilities and selectors, so they are checked in every
//! feature build.

use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};

use il_core::{
    Action, CategoricalCommittee, Committee, Driver, LabelledSet, Learner, LearnerError, Observation, Pick, Policy,
    Pool, SeedStreams, SeededRng, SelectError, Selection, Selector, Stream, UpdateStats,
};

use crate::{Scored, TopB, Utility, committee_for, select_top};

/// A utility with fixed values per pool index, counting its calls.
#[derive(Clone, Debug, Default)]
struct Table {
    values: Vec<f64>,
    /// Give this many values whatever is asked (to break the length contract).
    len: Option<usize>,
    calls: Arc<AtomicUsize>,
}

impl PartialEq for Table {
    fn eq(&self, other: &Self) -> bool {
        (&self.values, self.len) == (&other.values, other.len)
    }
}

impl Table {
    fn new(values: &[f64]) -> Self {
        Table {
            values: values.to_vec(),
            ..Default::default()
        }
    }
}

impl Utility for Table {
    fn name(&self) -> &str {
        "table"
    }
    fn utilities(
        &mut self,
        _: &Pool,
        states: &[usize],
        _: &mut dyn Learner,
        _: &mut SeededRng,
    ) -> Result<Vec<f64>, SelectError> {
        self.calls.fetch_add(1, Ordering::Relaxed);
        let mut out: Vec<f64> = states.iter().map(|&i| self.values[i]).collect();
        if let Some(n) = self.len {
            out.resize(n, 0.0);
        }
        Ok(out)
    }
}

/// A learner whose committee covers `states` states, whatever it is asked.
struct Committee2 {
    states: Option<usize>,
}

impl Policy for Committee2 {
    fn act(&mut self, _: &Observation) -> Result<Action, LearnerError> {
        Ok(Action::Discrete(0))
    }
}

impl Learner for Committee2 {
    fn update(&mut self, _: &LabelledSet, _: &mut SeededRng) -> Result<UpdateStats, LearnerError> {
        Ok(UpdateStats::default())
    }
    fn committee(&mut self, states: &[&Observation], _: &mut SeededRng) -> Result<Committee, LearnerError> {
        let n = self.states.unwrap_or(states.len());
        Ok(Committee::Categorical(CategoricalCommittee::new(
            n,
            1,
            2,
            [0.5, 0.5].repeat(n),
        )?))
    }
}

/// A pool whose state `i` is the one value `i`, driven by `drivers[i]`.
fn pool(drivers: &[Driver]) -> Pool {
    let points: Vec<[f32; 1]> = (0..drivers.len()).map(|i| [i as f32]).collect();
    crate::tests::pool(&points, drivers)
}

fn rng() -> SeededRng {
    SeedStreams::new(2).rng(Stream::Selection, 1, 0)
}

const L: Driver = Driver::Learner;
const E: Driver = Driver::Expert;

#[test]
fn top_b_ranks_learner_states_by_its_utility_and_keeps_it() {
    let pool = pool(&[L, E, L, L]);
    let utility = Table::new(&[0.2, 9.0, 0.7, 0.4]);
    let mut top = TopB::new(utility.clone());
    assert_eq!(top.utility(), &utility);
    assert_eq!(Selector::name(&top), "table");
    let s = top
        .select(&pool, &mut Committee2 { states: None }, 2, &mut rng())
        .unwrap();
    assert_eq!(
        s.picks,
        vec![
            Pick {
                index: 2,
                utility: Some(0.7)
            },
            Pick {
                index: 3,
                utility: Some(0.4)
            }
        ]
    );
    assert_eq!(top.into_inner(), utility);
}

#[test]
fn a_boxed_utility_is_the_utility() {
    let mut boxed: Box<dyn Utility> = Box::new(Table::new(&[1.5, 2.5, 3.5]));
    assert_eq!(boxed.name(), "table");
    let pool = pool(&[L, L, L]);
    let got = boxed
        .utilities(&pool, &[2, 0], &mut Committee2 { states: None }, &mut rng())
        .unwrap();
    assert_eq!(got, vec![3.5, 1.5]);
}

#[test]
fn select_top_refuses_wrong_lengths_and_nan_and_skips_an_empty_pool() {
    let learner = &mut Committee2 { states: None };
    let mut short = Table {
        len: Some(1),
        ..Table::new(&[0.0; 3])
    };
    let err = select_top(&mut short, &pool(&[L, L, L]), learner, 2, &mut rng()).unwrap_err();
    assert_eq!(err.to_string(), "utility `table` gave 1 values for 3 states");
    let mut nan = Table::new(&[0.0, 1.0, f64::NAN]);
    let err = select_top(&mut nan, &pool(&[L, E, L]), learner, 2, &mut rng()).unwrap_err();
    assert_eq!(err.to_string(), "utility `table` is NaN at pool state 2");
    let table = Table::new(&[1.0, 1.0]);
    let calls = table.calls.clone();
    let s = select_top(&mut table.clone(), &pool(&[E, E]), learner, 2, &mut rng()).unwrap();
    assert_eq!((s, calls.load(Ordering::Relaxed)), (Selection::default(), 0));
}

#[test]
fn committee_for_refuses_a_committee_of_other_states() {
    let pool = pool(&[L, L, L]);
    let c = committee_for(&pool, &[0, 2], &mut Committee2 { states: None }, &mut rng()).unwrap();
    assert_eq!(c.states(), 2);
    let err = committee_for(&pool, &[0, 2], &mut Committee2 { states: Some(1) }, &mut rng()).unwrap_err();
    assert_eq!(
        err.to_string(),
        "the learner's committee predicted 1 states, 2 were asked for"
    );
}

/// Picks fixed pool indices, with or without utilities.
struct Fixed {
    picks: Vec<Pick>,
    everything: bool,
}

impl Selector for Fixed {
    fn name(&self) -> &str {
        "fixed"
    }
    fn select(&mut self, _: &Pool, _: &mut dyn Learner, _: usize, _: &mut SeededRng) -> Result<Selection, SelectError> {
        Ok(Selection {
            picks: self.picks.clone(),
        })
    }
    fn labels_everything(&self) -> bool {
        self.everything
    }
}

fn fixed(indices: &[usize], utility: Option<f64>, everything: bool) -> Box<Fixed> {
    Box::new(Fixed {
        picks: indices.iter().map(|&index| Pick { index, utility }).collect(),
        everything,
    })
}

#[test]
fn scored_scores_picks_without_utilities_and_only_those() {
    let pool = pool(&[L, L, L, L]);
    let learner = &mut Committee2 { states: None };
    let table = Table::new(&[0.1, 0.2, 0.3, 0.4]);
    let mut scored = Scored::new(fixed(&[3, 1], None, false), Box::new(table.clone()));
    assert_eq!(scored.name(), "fixed");
    let s = scored.select(&pool, learner, 2, &mut rng()).unwrap();
    assert_eq!(
        s.picks,
        vec![
            Pick {
                index: 3,
                utility: Some(0.4)
            },
            Pick {
                index: 1,
                utility: Some(0.2)
            }
        ]
    );
    // Picks with utilities are left alone; no picks are not scored at all.
    let calls = table.calls.clone();
    let mut carried = Scored::new(fixed(&[0], Some(7.0), false), Box::new(table.clone()));
    let s = carried.select(&pool, learner, 2, &mut rng()).unwrap();
    assert_eq!(s.picks[0].utility, Some(7.0));
    let mut none = Scored::new(fixed(&[], None, false), Box::new(table.clone()));
    assert_eq!(
        none.select(&pool, learner, 2, &mut rng()).unwrap(),
        Selection::default()
    );
    assert_eq!(calls.load(Ordering::Relaxed), 1, "only the first selection was scored");
}

#[test]
fn scored_passes_labels_everything_through_and_refuses_a_short_utility() {
    let table = Table::new(&[0.0; 3]);
    assert!(Scored::new(fixed(&[], None, true), Box::new(table.clone())).labels_everything());
    assert!(!Scored::new(fixed(&[], None, false), Box::new(table.clone())).labels_everything());
    let short = Table { len: Some(1), ..table };
    let mut scored = Scored::new(fixed(&[0, 2], None, false), Box::new(short));
    let err = scored
        .select(&pool(&[L, L, L]), &mut Committee2 { states: None }, 2, &mut rng())
        .unwrap_err();
    assert_eq!(err.to_string(), "utility `table` gave 1 values for 2 picked states");
}
