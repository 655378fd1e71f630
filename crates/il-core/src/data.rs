//! The labelled set L and the unlabelled pool U of Algorithm 2.

use serde::{Deserialize, Serialize};

use crate::expert::Query;
use crate::obs::Observation;
use crate::space::Action;

/// Who chose the action at a visited state.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Driver {
    /// The learner acted; the state waits in the pool for selection.
    Learner,
    /// The expert acted (with probability beta); its action is a query and a label.
    Expert,
}

/// One visited state of the current iteration's rollouts.
#[derive(Clone, Debug, PartialEq)]
pub struct PoolEntry {
    /// What the learner saw.
    pub obs: Observation,
    /// What the expert labels from.
    pub expert_obs: Observation,
    /// Who acted at this state.
    pub driver: Driver,
    /// Episode of the iteration (0-based).
    pub episode: usize,
    /// Step within the episode (0-based).
    pub step: usize,
}

impl PoolEntry {
    /// The entry as a query to an expert.
    pub fn query(&self) -> Query<'_> {
        Query {
            obs: &self.obs,
            expert_obs: &self.expert_obs,
        }
    }
}

/// The unlabelled pool U_i: every state visited in one iteration's rollouts.
///
/// Expert-driven states are stored too (they say where the expert took the learner), but
/// selectors only choose among learner-driven ones: the expert already labelled the others.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Pool {
    entries: Vec<PoolEntry>,
}

impl Pool {
    /// An empty pool.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds a visited state.
    pub fn push(&mut self, entry: PoolEntry) {
        self.entries.push(entry);
    }

    /// All entries, in visiting order.
    pub fn entries(&self) -> &[PoolEntry] {
        &self.entries
    }

    /// Entry `i`.
    pub fn get(&self, i: usize) -> Option<&PoolEntry> {
        self.entries.get(i)
    }

    /// Number of entries.
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    /// Whether the pool is empty.
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// Indices of the learner-driven entries, the only ones a selector may choose.
    pub fn learner_indices(&self) -> Vec<usize> {
        (0..self.entries.len())
            .filter(|&i| self.entries[i].driver == Driver::Learner)
            .collect()
    }
}

/// The labelled set L: states and the expert's actions there, in the order they were labelled.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct LabelledSet {
    obs: Vec<Observation>,
    actions: Vec<Action>,
    drivers: Vec<Driver>,
    iterations: Vec<usize>,
}

impl LabelledSet {
    /// An empty set.
    pub fn new() -> Self {
        Self::default()
    }

    /// The bytes of memory the set holds: its lists' capacity, each continuous action's values,
    /// and the observations' heap blocks, a block that several observations share (a frame in
    /// several stacks) counted once. Allocator overhead is not included.
    pub fn heap_bytes(&self) -> usize {
        use std::mem::size_of;
        let mut total = self.obs.capacity() * size_of::<Observation>()
            + self.actions.capacity() * size_of::<Action>()
            + self.drivers.capacity() * size_of::<Driver>()
            + self.iterations.capacity() * size_of::<usize>();
        for a in &self.actions {
            if let Action::Continuous(v) = a {
                total += v.capacity() * size_of::<f32>();
            }
        }
        let mut seen = std::collections::HashSet::new();
        for o in &self.obs {
            o.heap_blocks(|address, bytes| {
                if seen.insert(address) {
                    total += bytes;
                }
            });
        }
        total
    }

    /// Adds a label gathered in `iteration` at a state where `driver` acted.
    pub fn push(&mut self, obs: Observation, action: Action, driver: Driver, iteration: usize) {
        self.obs.push(obs);
        self.actions.push(action);
        self.drivers.push(driver);
        self.iterations.push(iteration);
    }

    /// Number of labels.
    pub fn len(&self) -> usize {
        self.obs.len()
    }

    /// Whether the set is empty.
    pub fn is_empty(&self) -> bool {
        self.obs.is_empty()
    }

    /// The learner's observations, one per label.
    pub fn observations(&self) -> &[Observation] {
        &self.obs
    }

    /// The expert's actions, one per label.
    pub fn actions(&self) -> &[Action] {
        &self.actions
    }

    /// Who drove at each labelled state.
    pub fn drivers(&self) -> &[Driver] {
        &self.drivers
    }

    /// The iteration each label was gathered in.
    pub fn iterations(&self) -> &[usize] {
        &self.iterations
    }

    /// `(obs, action)` pairs.
    pub fn iter(&self) -> impl ExactSizeIterator<Item = (&Observation, &Action)> {
        self.obs.iter().zip(self.actions.iter())
    }

    /// Drops every label gathered after `iteration` (used when resuming from a checkpoint of an
    /// iteration that did not finish).
    pub fn truncate_to_iteration(&mut self, iteration: usize) {
        let keep = self.iterations.iter().take_while(|&&it| it <= iteration).count();
        self.obs.truncate(keep);
        self.actions.truncate(keep);
        self.drivers.truncate(keep);
        self.iterations.truncate(keep);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn entry(driver: Driver, step: usize) -> PoolEntry {
        let obs = Observation::vector(vec![step as f32]);
        PoolEntry {
            expert_obs: obs.clone(),
            obs,
            driver,
            episode: 0,
            step,
        }
    }

    #[test]
    fn only_learner_driven_states_are_selectable() {
        let mut pool = Pool::new();
        for (i, d) in [Driver::Expert, Driver::Learner, Driver::Expert, Driver::Learner]
            .into_iter()
            .enumerate()
        {
            pool.push(entry(d, i));
        }
        assert_eq!(pool.learner_indices(), vec![1, 3]);
    }

    #[test]
    fn truncating_drops_labels_of_later_iterations() {
        let mut set = LabelledSet::new();
        for it in [1, 1, 2, 3] {
            set.push(
                Observation::vector(vec![it as f32]),
                Action::Discrete(0),
                Driver::Learner,
                it,
            );
        }
        set.truncate_to_iteration(2);
        assert_eq!(set.len(), 3);
        assert_eq!(set.iterations(), &[1, 1, 2]);
    }

    #[test]
    fn heap_bytes_count_each_shared_frame_once() {
        use std::sync::Arc;
        // Stacks of 4 frames of 84 x 84 bytes, sliding by one frame per state, as Invaders makes.
        let frames: Vec<Arc<[u8]>> = (0..103).map(|i| Arc::from(vec![i as u8; 84 * 84])).collect();
        let mut set = LabelledSet::new();
        for t in 0..100 {
            let obs = Observation::stacked_frames(frames[t..t + 4].to_vec(), 84, 84).unwrap();
            set.push(obs, Action::Discrete(1), Driver::Learner, 0);
        }
        let bytes = set.heap_bytes();
        // 103 distinct frames, not 400 (2.8 MB); each state adds its list of 4 frame pointers, a
        // shape and its slots in the set's lists (about 250 bytes with the lists' spare room).
        let frame_bytes = 103 * (84 * 84 + 16);
        assert!(bytes >= frame_bytes, "{bytes}");
        assert!(
            bytes < frame_bytes + 100 * 300,
            "{bytes} counts shared frames more than once"
        );

        let mut vectors = LabelledSet::new();
        vectors.push(
            Observation::vector(vec![0.0; 28]),
            Action::Continuous(vec![0.0; 4]),
            Driver::Expert,
            0,
        );
        // 28 f32 values and their counts, a one-dimension shape, 4 action values and the lists.
        assert!(vectors.heap_bytes() >= 28 * 4 + 16 + 8 + 16 + 4 * 4);
    }
}
