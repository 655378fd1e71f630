//! Helpers shared by the il-nets integration tests: seeded streams, labelled sets, a nonlinear
//! classification problem and the thesis's learners as `data/experiments` defines them.

#![allow(dead_code)] // Each test binary uses its own subset.

use il_core::Policy;
use il_core::{Action, Driver, LabelledSet, Observation, SeededRng};
use il_nets::{NetConfig, NetLearner};
use rand::{RngExt, SeedableRng};

/// A learner of the thesis's experiments, as `data/experiments` defines it: the defaults of figure
/// `figure`, with method `method`'s overrides when given.
pub fn experiment_learner(figure: &str, method: Option<&str>) -> NetConfig {
    serde_json::from_value(il_experiments::learner(figure, method).unwrap()).unwrap()
}

pub fn rng(seed: u64) -> SeededRng {
    SeededRng::seed_from_u64(seed)
}

pub fn set(points: &[(Vec<f32>, Action)]) -> LabelledSet {
    let mut l = LabelledSet::new();
    for (x, a) in points {
        l.push(Observation::vector(x.clone()), a.clone(), Driver::Learner, 0);
    }
    l
}

/// Two interleaved spirals-like rings: class by radius band, not linearly separable.
pub fn rings(n: usize, seed: u64) -> Vec<(Vec<f32>, Action)> {
    let mut r = rng(seed);
    (0..n)
        .map(|_| {
            let x: f32 = r.random_range(-1.0..1.0);
            let y: f32 = r.random_range(-1.0..1.0);
            let rad = (x * x + y * y).sqrt();
            let class = if rad < 0.45 {
                0
            } else if rad < 0.8 {
                1
            } else {
                2
            };
            (vec![x, y], Action::Discrete(class))
        })
        .collect()
}

pub fn accuracy(learner: &mut NetLearner, data: &[(Vec<f32>, Action)]) -> f64 {
    let hits = data
        .iter()
        .filter(|(x, a)| learner.act(&Observation::vector(x.clone())).unwrap() == *a)
        .count();
    hits as f64 / data.len() as f64
}

pub fn small_categorical() -> NetConfig {
    let mut c = NetConfig::categorical(2, 3, vec![32, 32]);
    c.training.learning_rate = 3e-3;
    c
}
