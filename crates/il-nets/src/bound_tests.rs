//! The heteroscedastic head's log-variance bound in training: on exact labels the raw output
//! settles at the bound `log_var_min` instead of drifting away from it.

use il_core::{Action, Driver, LabelledSet, Observation, SeededRng};
use rand::{RngExt, SeedableRng};

use crate::config::{DEFAULT_LOG_VAR_MIN, NetConfig};
use crate::learner::{NetLearner, tensor2};
use crate::net::Noise;

/// `n` states on [-1, 1] labelled exactly as the scripted Fetch experts label: dimension 0 is
/// `sign(x)`, dimension 1 always +1.
fn exact_labels(n: usize, seed: u64) -> LabelledSet {
    let mut rng = SeededRng::seed_from_u64(seed);
    let mut set = LabelledSet::new();
    for _ in 0..n {
        let x: f32 = rng.random_range(-1.0..1.0);
        let sign = if x > 0.0 { 1.0 } else { -1.0 };
        set.push(
            Observation::vector(vec![x]),
            Action::Continuous(vec![sign, 1.0]),
            Driver::Learner,
            0,
        );
    }
    set
}

/// The raw (unbounded) log-variance output of the deterministic net at `states`, `[state][dim]`.
fn raw_log_vars(learner: &NetLearner, states: &[f32]) -> Vec<Vec<f32>> {
    let x = tensor2(states.to_vec(), states.len(), 1, &learner.valid_device);
    let out = learner.valid_net().forward_dense(x, Noise::default(), None);
    let flat = out.log_var.unwrap().into_data().try_to_vec::<f32>().unwrap();
    flat.chunks(2).map(<[f32]>::to_vec).collect()
}

#[test]
fn on_exact_labels_the_raw_log_variance_rests_at_its_bound_instead_of_drifting_away() {
    // The thesis's Fetch learner (concrete dropout, heteroscedastic) fitted long on exact labels.
    // With the earlier one-sided smooth floor `m + (x + sqrt(x^2 + 4)) / 2`, `x = r - m`, the
    // loss keeps pulling the raw output `r` down and Adam follows at its step size whatever the
    // gradient's size: measured 2026-12-20 with that form in place, this test failed with a raw
    // log-variance of -348 at state -0.9 against a floor of -10 (on PickAndPlace, -2,240 by
    // update 785), out of reach of any later error. The bound `m + sqrt((r - m)^2 + 1) - 1` has
    // its least value at `r = m`, so there it stays.
    let mut config = NetConfig::gaussian(1, vec![1.0, 1.0], vec![64, 64]);
    config.training.epochs = 10;
    let mut learner = NetLearner::new(config, 3).unwrap();
    let data = exact_labels(400, 1);
    let mut rng = SeededRng::seed_from_u64(4);
    for _ in 0..40 {
        learner.train(&data, &mut rng).unwrap();
    }
    let m = DEFAULT_LOG_VAR_MIN;
    let probes = [-0.9f32, -0.7, -0.5, 0.5, 0.7, 0.9];
    for (x, raw) in probes.iter().zip(raw_log_vars(&learner, &probes)) {
        for (dim, r) in raw.iter().enumerate() {
            assert!(
                (r - m).abs() < 3.0,
                "state {x}, dimension {dim}: raw log-variance {r}, bound {m}"
            );
        }
    }
}
