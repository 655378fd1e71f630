//! The original code's training and action rules, as behaviour: the heteroscedastic learner on
//! exact labels (the smooth log-variance bound against the original's unbounded one), the
//! evaluation action rule, the minibatch switch and capped updates.

mod common;

use common::{rings, rng, set, small_categorical};
use il_core::{Action, Learner, Observation};
use il_nets::{HeadConfig, NetConfig, NetLearner, NetsError, TrainConfig};
use rand::RngExt;

/// Exact labels in {-1, +1} for 1-d states on [-1, 1]: dimension 0 is `sign(x)` (flipped where
/// `flip`), dimension 1 always exactly +1, as the scripted Fetch experts' gripper commands.
fn exact_sign_labels(n: usize, flip: bool, seed: u64) -> Vec<(Vec<f32>, Action)> {
    let mut r = rng(seed);
    (0..n)
        .map(|_| {
            let x: f32 = r.random_range(-1.0..1.0);
            let sign = if (x > 0.0) != flip { 1.0 } else { -1.0 };
            (vec![x], Action::Continuous(vec![sign, 1.0]))
        })
        .collect()
}

/// Share of `test` states whose learned mean has the label's sign in every dimension.
fn sign_agreement(learner: &NetLearner, test: &[(Vec<f32>, Action)]) -> f64 {
    let obs: Vec<Observation> = test.iter().map(|(x, _)| Observation::vector(x.clone())).collect();
    let refs: Vec<&Observation> = obs.iter().collect();
    let p = learner.predict(&refs).unwrap();
    let hits = test
        .iter()
        .zip(p.values.chunks_exact(2))
        .filter(|((_, a), mean)| {
            let Action::Continuous(a) = a else { unreachable!() };
            a.iter().zip(mean.iter()).all(|(a, m)| a * m > 0.0)
        })
        .count();
    hits as f64 / test.len() as f64
}

#[test]
fn the_heteroscedastic_learner_relearns_a_sign_switch_on_exact_labels() {
    // The thesis's Fetch learner (concrete dropout, heteroscedastic, clipping at 50) on exact
    // +-1 labels, first fitted until the log-variances sit at their bound, then given the opposite
    // sign on dimension 0. A hard clamp of the log-variance passes no gradient there and the
    // saturated tanh mean stays on the old sign; the smooth bound lets both move: the learner
    // first raises the log-variance where it is wrong (to about ln 4, the squared error), then
    // moves the saturated mean. Measured 2026-12-20: the sign flips at update 65 of the 100. The
    // earlier one-sided floor flipped it at update 17, but on these labels its raw log-variance
    // drifts without bound (see the bound's unit test in src/bound_tests.rs).
    let mut config = NetConfig::gaussian(1, vec![1.0, 1.0], vec![64, 64]);
    config.training.epochs = 10;
    let mut learner = NetLearner::new(config, 3).unwrap();
    let mut tr = rng(4);
    let before = set(&exact_sign_labels(400, false, 1));
    for _ in 0..10 {
        learner.update(&before, &mut tr).unwrap();
    }
    let fitted = sign_agreement(&learner, &exact_sign_labels(200, false, 2));
    let probe: Vec<Observation> = (0..20)
        .map(|i| Observation::vector(vec![-0.95 + 0.1 * i as f32]))
        .collect();
    let refs: Vec<&Observation> = probe.iter().collect();
    let bound_reached = learner.predict(&refs).unwrap().log_vars.unwrap()[1];
    assert!(fitted > 0.95, "first fit agrees on {fitted:.3} of the states");
    assert!(
        bound_reached < -5.0,
        "the exact constant label drives its log-variance towards the bound of -10: {bound_reached}"
    );
    let after = set(&exact_sign_labels(400, true, 5));
    for _ in 0..100 {
        let stats = learner.update(&after, &mut tr).unwrap();
        assert!(stats.loss.is_some_and(f64::is_finite), "{stats:?}");
    }
    let switched = sign_agreement(&learner, &exact_sign_labels(200, true, 6));
    assert!(
        switched > 0.9,
        "after the switch the means agree with the new signs on {switched:.3}"
    );
}

#[test]
fn the_original_unbounded_log_variance_turns_nan_on_exact_labels() {
    // Why the bound is the default: without it, the first fit of the test above fails.
    let mut config = NetConfig::gaussian(1, vec![1.0, 1.0], vec![64, 64]);
    if let HeadConfig::Gaussian { log_var_min, .. } = &mut config.head {
        *log_var_min = None;
    }
    let mut learner = NetLearner::new(config, 3).unwrap();
    let data = set(&exact_sign_labels(400, false, 1));
    let mut tr = rng(4);
    let failed = (0..10).find_map(|_| learner.train(&data, &mut tr).err());
    assert!(
        matches!(failed, Some(NetsError::NotFinite { .. })),
        "expected a non-finite loss, got {failed:?}"
    );
}

#[test]
fn an_update_capped_at_an_epoch_boundary_is_that_many_full_epochs() {
    // 64 labels in minibatches of 32: a cap of 2 steps ends exactly with the first epoch, and must
    // give the same weights, loss and random stream as one uncapped epoch (no shuffle drawn for
    // an epoch that takes no step).
    let data = set(&rings(64, 1));
    let run = |training: TrainConfig| {
        let mut config = small_categorical();
        config.training = training;
        let mut l = NetLearner::new(config, 1).unwrap();
        let mut r = rng(2);
        let stats = l.update(&data, &mut r).unwrap();
        let probe = Observation::vector(vec![0.1, 0.2]);
        (stats, l.predict(&[&probe]).unwrap().values, r.random::<u64>())
    };
    let capped = run(TrainConfig {
        max_steps: Some(2),
        ..small_categorical().training
    });
    let one_epoch = run(TrainConfig {
        epochs: 1,
        ..small_categorical().training
    });
    assert!(capped.0.loss.is_some(), "{:?}", capped.0);
    assert_eq!(capped, one_epoch);
}

#[test]
fn large_batches_take_over_above_their_label_count() {
    let steps = |above_labels: usize| {
        let mut config = small_categorical();
        config.training.batch_size = 4;
        config.training.large_batches = Some(il_nets::LargeBatches {
            above_labels,
            batch_size: 1024,
        });
        let mut l = NetLearner::new(config, 1).unwrap();
        l.update(&set(&rings(10, 1)), &mut rng(1)).unwrap().steps
    };
    assert_eq!(steps(10), 10 * 3, "10 labels are not above 10: minibatches of 4");
    assert_eq!(steps(9), 10, "above 9 labels: one minibatch of 1024 per epoch");
}

#[test]
fn evaluation_acts_as_the_original_deterministic_for_mc_dropout_one_pass_for_concrete() {
    let obs: Vec<Observation> = (0..8)
        .map(|i| Observation::vector(vec![0.2 * i as f32 - 0.7, 0.3]))
        .collect();
    // MC dropout rolling out on 32 passes still evaluates the deterministic net.
    let mut config = small_categorical();
    config.act_passes = 32;
    let mut mc = NetLearner::new(config, 2).unwrap();
    mc.update(&set(&rings(200, 3)), &mut rng(4)).unwrap();
    for o in &obs {
        let p = mc.predict(&[o]).unwrap().values;
        let argmax = (1..3).fold(0, |b, i| if p[i] > p[b] { i } else { b });
        assert_eq!(mc.act_eval(o).unwrap(), Action::Discrete(argmax));
    }
    // Concrete dropout evaluates one stochastic pass: not the deterministic mean, different
    // from call to call, and the same for the same seed and calls.
    let concrete = |eval_passes: Option<usize>| {
        let mut config = NetConfig::gaussian(2, vec![1.0], vec![16]);
        config.eval_passes = eval_passes;
        let mut l = NetLearner::new(config, 5).unwrap();
        let means: Vec<f32> = obs.iter().map(|o| l.predict(&[o]).unwrap().values[0]).collect();
        let acts: Vec<f32> = obs
            .iter()
            .map(|o| match l.act_eval(o).unwrap() {
                Action::Continuous(v) => v[0],
                Action::Discrete(_) => unreachable!(),
            })
            .collect();
        (means, acts)
    };
    let (means, acts) = concrete(None);
    assert!(means.iter().zip(&acts).any(|(m, a)| m != a), "{means:?} {acts:?}");
    assert_eq!(concrete(None), (means.clone(), acts), "seeded");
    let (means, deterministic) = concrete(Some(0));
    assert_eq!(means, deterministic, "eval_passes 0: the deterministic net");
}
