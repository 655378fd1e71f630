//! The CNN learner path on real pixels: the Invaders figure's CNN learner fits expert labels of
//! stacked u8 frames from the Invaders env, well above always answering the most common label
//! (measured 2026-12-15: accuracy 1.0 on 48 states, the most common label 0.46).

use il_core::rand::SeedableRng;
use il_core::{Action, Driver, Env, Expert, LabelledSet, Observation, Policy, Query, SeededRng};
use il_envs::{Invaders, InvadersExpert};
use il_nets::{NetConfig, NetLearner};

/// A learner of the thesis's experiments, as `data/experiments` defines it: the defaults of figure
/// `figure`, with method `method`'s overrides when given.
fn experiment_learner(figure: &str, method: Option<&str>) -> NetConfig {
    serde_json::from_value(il_experiments::learner(figure, method).unwrap()).unwrap()
}

/// Every 6th state of an expert-played episode (and the expert's label), `n` of them.
fn expert_states(n: usize) -> Vec<(Observation, Action)> {
    let mut env = Invaders::pixels();
    let mut expert = InvadersExpert;
    let reset = env.reset(21).unwrap();
    let (mut obs, mut expert_obs) = (reset.obs, reset.expert_obs);
    let mut out = vec![];
    for t in 0.. {
        let a = expert
            .label(Query {
                obs: &obs,
                expert_obs: &expert_obs,
            })
            .unwrap();
        if t % 6 == 0 {
            out.push((obs.clone(), a.clone()));
            if out.len() == n {
                break;
            }
        }
        let step = env.step(&a).unwrap();
        assert!(!step.done(), "the episode ended after {t} steps");
        (obs, expert_obs) = (step.obs, step.expert_obs);
    }
    out
}

fn accuracy(learner: &mut NetLearner, data: &[(Observation, Action)]) -> f64 {
    data.iter().filter(|(o, a)| learner.act(o).unwrap() == *a).count() as f64 / data.len() as f64
}

#[test]
fn the_invaders_cnn_fits_expert_labels_of_stacked_frames() {
    let data = expert_states(48);
    assert_eq!(data[0].0.shape(), &[4, 84, 84]);
    assert!(data[0].0.frames().is_some(), "pixel observations are shared u8 frames");
    let mut set = LabelledSet::new();
    for (o, a) in &data {
        set.push(o.clone(), a.clone(), Driver::Expert, 0);
    }
    // DAgger's learner: the figure's CNN, trained for all its epochs every update.
    let mut learner = NetLearner::new(experiment_learner("invaders-pixels", Some("dagger")), 3).unwrap();
    let mut rng = SeededRng::seed_from_u64(4);
    let before = accuracy(&mut learner, &data);
    let first = learner.train(&set, &mut rng).unwrap().loss.unwrap();
    let mut last = first;
    for _ in 0..5 {
        last = learner.train(&set, &mut rng).unwrap().loss.unwrap();
    }
    let after = accuracy(&mut learner, &data);
    // The baseline a learner that ignores the pixels reaches: always the most common label.
    let mut counts = std::collections::BTreeMap::new();
    for (_, a) in &data {
        *counts.entry(format!("{a:?}")).or_insert(0usize) += 1;
    }
    let majority = *counts.values().max().unwrap() as f64 / data.len() as f64;
    assert!(last < 0.5 * first, "loss {first} -> {last}");
    assert!(
        after > before && after >= 0.8 && after >= majority + 0.2,
        "training accuracy {before} -> {after}; always the most common label: {majority} ({counts:?})"
    );
}
