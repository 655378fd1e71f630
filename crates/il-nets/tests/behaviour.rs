//! Behaviour of the net learners: fitting, heteroscedastic noise, concrete rates, committees,
//! determinism, save/load, backends and bad input.

mod common;

use common::{accuracy, experiment_learner, rings, rng, set, small_categorical};
use il_core::{Action, Committee, Driver, LabelledSet, Learner, Observation, Policy, SeededRng};
use il_nets::{Backend, DropoutConfig, GaussianLoss, HeadConfig, NetConfig, NetLearner, NetsError, TrainConfig};
use rand::RngExt;

#[test]
fn categorical_fits_a_nonlinear_problem() {
    let train = rings(600, 1);
    let test = rings(300, 2);
    let mut learner = NetLearner::new(small_categorical(), 7).unwrap();
    let before = accuracy(&mut learner, &test);
    let data = set(&train);
    let mut r = rng(3);
    let mut stats = None;
    for _ in 0..8 {
        stats = Some(learner.update(&data, &mut r).unwrap());
    }
    let stats = stats.unwrap();
    assert_eq!(stats.steps, 10 * 600usize.div_ceil(32));
    let after = accuracy(&mut learner, &test);
    // Always answering the most common class (the outer band, about half the square) scores:
    let majority = (0..3)
        .map(|c| test.iter().filter(|(_, a)| *a == Action::Discrete(c)).count())
        .max()
        .unwrap() as f64
        / test.len() as f64;
    assert!(
        after > 0.9 && after > majority + 0.3,
        "held-out accuracy {after:.3} (before training {before:.3}, the most common class {majority:.3})"
    );
    // The loss is summed over each minibatch of 32, as the original's cross-entropy.
    let per_row = stats.loss.unwrap() / 32.0;
    assert!(
        per_row < 0.2,
        "final loss per row {per_row} ({:?} per minibatch)",
        stats.loss
    );
}

#[test]
fn heteroscedastic_head_finds_where_the_noise_is() {
    // y = 0.5 sin(3x) with noise 0.02 for x < 0 and 0.3 for x > 0.
    let mut r = rng(11);
    let normal = |r: &mut SeededRng| {
        let u1: f32 = r.random_range(1e-6..1.0);
        let u2: f32 = r.random();
        (-2.0 * u1.ln()).sqrt() * (std::f32::consts::TAU * u2).cos()
    };
    let points: Vec<(Vec<f32>, Action)> = (0..800)
        .map(|_| {
            let x: f32 = r.random_range(-1.0..1.0);
            let sigma = if x < 0.0 { 0.02 } else { 0.3 };
            let y = 0.5 * (3.0 * x).sin() + sigma * normal(&mut r);
            (vec![x], Action::Continuous(vec![y]))
        })
        .collect();
    let mut config = NetConfig::gaussian(1, vec![2.0], vec![64, 64]);
    config.training.learning_rate = 3e-3;
    let mut learner = NetLearner::new(config, 5).unwrap();
    let data = set(&points);
    let mut tr = rng(6);
    for _ in 0..8 {
        learner.update(&data, &mut tr).unwrap();
    }
    let probe = |lo: f32, hi: f32| -> Vec<Observation> {
        (0..20)
            .map(|i| Observation::vector(vec![lo + (hi - lo) * i as f32 / 19.0]))
            .collect()
    };
    let mean_var = |obs: &[Observation]| {
        let refs: Vec<&Observation> = obs.iter().collect();
        let p = learner.predict(&refs).unwrap();
        let lv = p.log_vars.unwrap();
        lv.iter().map(|l| f64::from(l.exp())).sum::<f64>() / lv.len() as f64
    };
    let quiet = mean_var(&probe(-0.9, -0.2));
    let noisy = mean_var(&probe(0.2, 0.9));
    // The true variances are 4e-4 and 0.09; measured 2026-12-15: 0.0008 and 0.106. The loss's
    // optimum is exp(log_var) = error^2, so a loss off by a factor 2 in either term would put
    // the noisy region's variance at 0.045 or 0.18, outside the band of 1.5x either way.
    assert!(
        noisy > 10.0 * quiet,
        "predicted variance {noisy:.4} where noisy, {quiet:.5} where quiet"
    );
    assert!(
        noisy > 0.06 && noisy < 0.135,
        "noisy-region variance {noisy:.4}, true 0.09 (measured 0.106)"
    );
}

#[test]
fn concrete_drop_rates_fall_as_the_labelled_set_grows() {
    let rates_after = |n: usize| {
        let mut r = rng(21);
        let points: Vec<(Vec<f32>, Action)> = (0..n)
            .map(|_| {
                let x: f32 = r.random_range(-1.0..1.0);
                let y: f32 = r.random_range(-1.0..1.0);
                (vec![x, y], Action::Continuous(vec![0.6 * x - 0.3 * y * x]))
            })
            .collect();
        let mut config = NetConfig::gaussian(2, vec![1.0], vec![32, 32]);
        config.training.max_steps = Some(400);
        config.training.epochs = 1000;
        config.training.learning_rate = 3e-3;
        let mut learner = NetLearner::new(config, 9).unwrap();
        let stats = learner.update(&set(&points), &mut rng(22)).unwrap();
        let rates = learner.drop_rates();
        // The update reports the rates it learned (they go into the run's records).
        let reported: Vec<f32> = stats.dropout_rates.iter().map(|&r| r as f32).collect();
        assert_eq!(reported, rates.iter().map(|d| d.rate).collect::<Vec<_>>());
        rates
    };
    let small = rates_after(16);
    let large = rates_after(4096);
    assert_eq!(small.len(), 4, "trunk.0, trunk.1, head, log_var: {small:?}");
    let names: Vec<&str> = small.iter().map(|d| d.layer.as_str()).collect();
    assert_eq!(names, ["trunk.0", "trunk.1", "head", "log_var"]);
    let mean = |r: &[il_nets::DropRate]| r.iter().map(|d| d.rate).sum::<f32>() / r.len() as f32;
    assert!(
        mean(&large) < 0.7 * mean(&small),
        "mean rate with 4096 labels {:.4} vs 16 labels {:.4}\n{large:?}\n{small:?}",
        mean(&large),
        mean(&small)
    );
    assert!(
        mean(&large) < 0.1,
        "rates start at 0.1 and should fall with many labels: {large:?}"
    );
}

fn probs(c: &Committee) -> &il_core::CategoricalCommittee {
    match c {
        Committee::Categorical(c) => c,
        Committee::Gaussian(_) => panic!("expected a categorical committee"),
    }
}

/// Jensen-Shannon disagreement (bits) of state `s`'s members.
fn js(c: &il_core::CategoricalCommittee, s: usize) -> f64 {
    let k = c.classes();
    let rows: Vec<&[f32]> = c.state(s).chunks_exact(k).collect();
    let h = |p: &[f64]| -p.iter().filter(|x| **x > 0.0).map(|x| x * x.log2()).sum::<f64>();
    let mean: Vec<f64> = (0..k)
        .map(|j| rows.iter().map(|r| f64::from(r[j])).sum::<f64>() / rows.len() as f64)
        .collect();
    let mean_h = rows
        .iter()
        .map(|r| h(&r.iter().map(|x| f64::from(*x)).collect::<Vec<_>>()))
        .sum::<f64>()
        / rows.len() as f64;
    h(&mean) - mean_h
}

#[test]
fn committee_passes_differ_with_dropout_and_agree_without() {
    let obs: Vec<Observation> = rings(5, 4).into_iter().map(|(x, _)| Observation::vector(x)).collect();
    let refs: Vec<&Observation> = obs.iter().collect();
    let mut on = NetLearner::new(small_categorical(), 1).unwrap();
    let c = on.committee(&refs, &mut rng(2)).unwrap();
    let c = probs(&c);
    assert_eq!((c.states(), c.members(), c.classes()), (5, 32, 3));
    let first = &c.state(0)[..3];
    assert!(
        c.state(0).chunks_exact(3).any(|m| m != first),
        "all 32 passes equal with dropout 0.05"
    );

    let mut config = small_categorical();
    config.dropout = DropoutConfig::Mc { rate: 0.0 };
    let mut off = NetLearner::new(config, 1).unwrap();
    let c = off.committee(&refs, &mut rng(2)).unwrap();
    let c = probs(&c);
    let det = off.predict(&refs).unwrap();
    for s in 0..5 {
        for m in c.state(s).chunks_exact(3) {
            assert_eq!(m, &det.values[s * 3..s * 3 + 3], "state {s}: pass differs with rate 0");
        }
    }
}

#[test]
fn committee_disagrees_more_far_from_the_data() {
    // Training data on the segment x in [-1, 1], y = 0: class by the sign of x.
    let mut r = rng(31);
    let train: Vec<(Vec<f32>, Action)> = (0..400)
        .map(|_| {
            let x: f32 = r.random_range(-1.0..1.0);
            (vec![x, 0.0], Action::Discrete(usize::from(x > 0.0)))
        })
        .collect();
    let mut config = NetConfig::categorical(2, 2, vec![32, 32, 32]);
    config.dropout = DropoutConfig::Mc { rate: 0.2 };
    let mut learner = NetLearner::new(config, 3).unwrap();
    let data = set(&train);
    let mut tr = rng(32);
    for _ in 0..3 {
        learner.update(&data, &mut tr).unwrap();
    }
    let on: Vec<Observation> = (0..40)
        .map(|i| Observation::vector(vec![-0.95 + i as f32 * 0.05, 0.0]))
        .collect();
    let far: Vec<Observation> = (0..40)
        .map(|i| Observation::vector(vec![-0.95 + i as f32 * 0.05, 3.0]))
        .collect();
    let mean_js = |obs: &[Observation], learner: &mut NetLearner| {
        let refs: Vec<&Observation> = obs.iter().collect();
        let c = learner.committee(&refs, &mut rng(33)).unwrap();
        let c = probs(&c);
        (0..c.states()).map(|s| js(c, s)).sum::<f64>() / c.states() as f64
    };
    let near = mean_js(&on, &mut learner);
    let away = mean_js(&far, &mut learner);
    assert!(
        away > 1.5 * near,
        "mean JS far from the data {away:.4} vs on it {near:.4}"
    );
}

#[test]
fn same_seed_same_weights_and_predictions() {
    let data = set(&rings(100, 5));
    let obs: Vec<Observation> = rings(7, 6).into_iter().map(|(x, _)| Observation::vector(x)).collect();
    let refs: Vec<&Observation> = obs.iter().collect();
    let run = |seed: u64| {
        let mut l = NetLearner::new(small_categorical(), seed).unwrap();
        let stats = l.update(&data, &mut rng(8)).unwrap();
        let c = l.committee(&refs, &mut rng(9)).unwrap();
        (l.predict(&refs).unwrap(), c, stats)
    };
    let (p1, c1, s1) = run(4);
    let (p2, c2, s2) = run(4);
    let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&p1.values), bits(&p2.values));
    assert_eq!(c1, c2);
    assert_eq!(s1, s2);
    let (p3, _, _) = run(5);
    assert_ne!(bits(&p1.values), bits(&p3.values), "a different seed gave the same net");
}

#[test]
fn same_seed_and_updates_write_the_same_learner_file_byte_for_byte() {
    // Weights, Adam state and the parameters' ids: a saved learner is a pure function of the
    // seed, the config and the calls, so run folders can be compared with a checksum.
    let data = set(&rings(100, 5));
    let bytes = |config: NetConfig| {
        let mut l = NetLearner::new(config, 4).unwrap();
        l.update(&data, &mut rng(8)).unwrap();
        l.to_bytes().unwrap()
    };
    assert_eq!(bytes(small_categorical()), bytes(small_categorical()));
    let mut concrete = small_categorical();
    concrete.dropout = DropoutConfig::concrete();
    assert_eq!(bytes(concrete.clone()), bytes(concrete));
}

#[test]
fn save_load_predicts_and_trains_on_identically() {
    let dir = std::env::temp_dir().join(format!("il-nets-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("learner.qenet");
    let points: Vec<(Vec<f32>, Action)> = (0..64)
        .map(|i| {
            let x = i as f32 / 32.0 - 1.0;
            (vec![x, x * x], Action::Continuous(vec![0.5 * x, -0.2]))
        })
        .collect();
    let data = set(&points);
    let mut a = NetLearner::new(NetConfig::gaussian(2, vec![1.0, 1.0], vec![16, 16]), 12).unwrap();
    a.update(&data, &mut rng(1)).unwrap();
    a.save(&path).unwrap();
    let mut b = NetLearner::load(&path).unwrap();
    assert_eq!(a.config(), b.config());
    assert_eq!(a.drop_rates(), b.drop_rates());
    let obs: Vec<Observation> = points
        .iter()
        .take(9)
        .map(|(x, _)| Observation::vector(x.clone()))
        .collect();
    let refs: Vec<&Observation> = obs.iter().collect();
    assert_eq!(a.predict(&refs).unwrap(), b.predict(&refs).unwrap());
    assert_eq!(
        a.committee(&refs, &mut rng(2)).unwrap(),
        b.committee(&refs, &mut rng(2)).unwrap()
    );
    // The Adam state came along: one more update gives the same weights.
    let sa = a.update(&data, &mut rng(3)).unwrap();
    let sb = b.update(&data, &mut rng(3)).unwrap();
    assert_eq!(sa, sb);
    assert_eq!(a.predict(&refs).unwrap(), b.predict(&refs).unwrap());

    let missing = dir.join("nope.qenet");
    let err = NetLearner::load(&missing).unwrap_err();
    assert!(
        matches!(err, NetsError::Io { .. }) && err.to_string().contains("nope.qenet"),
        "{err}"
    );
    std::fs::write(&missing, b"not a learner").unwrap();
    let err = NetLearner::load(&missing).unwrap_err();
    assert!(matches!(err, NetsError::BadFile { .. }), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn backends_agree_on_the_same_weights() {
    let data = set(&rings(96, 13));
    let obs: Vec<Observation> = rings(6, 14).into_iter().map(|(x, _)| Observation::vector(x)).collect();
    let refs: Vec<&Observation> = obs.iter().collect();
    let run = |backend: Backend| {
        let mut config = small_categorical();
        config.backend = backend;
        config.training.epochs = 2;
        let mut l = NetLearner::new(config, 15).unwrap();
        let init = l.predict(&refs).unwrap().values;
        l.update(&data, &mut rng(16)).unwrap();
        let committee = l.committee(&refs, &mut rng(17)).unwrap();
        (init, l.predict(&refs).unwrap().values, committee)
    };
    let (fi, ft, fc) = run(Backend::Flex);
    let (ni, nt, nc) = run(Backend::NdArray);
    let close = |a: &[f32], b: &[f32], tol: f32, what: &str| {
        for (i, (x, y)) in a.iter().zip(b).enumerate() {
            assert!((x - y).abs() <= tol, "{what} {i}: flex {x} vs ndarray {y}");
        }
    };
    close(&fi, &ni, 1e-6, "initial probability");
    close(&ft, &nt, 1e-4, "trained probability");
    let (Committee::Categorical(f), Committee::Categorical(n)) = (fc, nc) else {
        panic!("categorical committees expected")
    };
    for s in 0..f.states() {
        close(f.state(s), n.state(s), 1e-4, "committee probability");
    }
}

#[test]
fn capped_updates_take_at_most_k_steps() {
    let mut config = small_categorical();
    config.training = TrainConfig {
        max_steps: Some(5),
        ..TrainConfig::default()
    };
    let mut l = NetLearner::new(config, 1).unwrap();
    let stats = l.update(&set(&rings(1000, 1)), &mut rng(1)).unwrap();
    assert_eq!(stats.steps, 5);
    assert!(stats.loss.unwrap().is_finite());
    let stats = l.update(&set(&rings(10, 1)), &mut rng(1)).unwrap();
    assert_eq!(stats.steps, 5, "10 epochs of one minibatch, capped at 5");
}

#[test]
fn greedy_from_the_mean_of_passes_is_seeded() {
    let mut config = small_categorical();
    config.act_passes = 32;
    let obs = Observation::vector(vec![0.3, -0.2]);
    let acts = |config: NetConfig| {
        let mut l = NetLearner::new(config, 2).unwrap();
        l.update(&set(&rings(200, 3)), &mut rng(4)).unwrap();
        (0..5).map(|_| l.act(&obs).unwrap()).collect::<Vec<_>>()
    };
    assert_eq!(acts(config.clone()), acts(config.clone()));
    assert!(matches!(acts(config)[0], Action::Discrete(a) if a < 3));
}

#[test]
fn bad_input_is_an_error_naming_what_is_wrong() {
    let mut l = NetLearner::new(experiment_learner("lunar-lander", None), 0).unwrap();
    let err = l.act(&Observation::vector(vec![0.0; 7])).unwrap_err().to_string();
    assert!(err.contains("[7]") && err.contains("[8]"), "{err}");
    let mut nan = vec![0.0; 8];
    nan[3] = f32::NAN;
    let err = l.act(&Observation::vector(nan.clone())).unwrap_err().to_string();
    assert!(err.contains("NaN") && err.contains("value 3"), "{err}");
    let err = l.update(&LabelledSet::new(), &mut rng(0)).unwrap_err().to_string();
    assert!(err.contains("empty"), "{err}");
    let bad_label = set(&[(vec![0.0; 8], Action::Discrete(4))]);
    let err = l.update(&bad_label, &mut rng(0)).unwrap_err().to_string();
    assert!(err.contains("label 0") && err.contains("below 4"), "{err}");
    let nan_data = set(&[(vec![0.0; 8], Action::Discrete(1)), (nan, Action::Discrete(0))]);
    let err = l.update(&nan_data, &mut rng(0)).unwrap_err().to_string();
    assert!(err.contains("observation 1"), "{err}");
    let err = l.committee(&[], &mut rng(0)).unwrap_err().to_string();
    assert!(err.contains("at least one state"), "{err}");
    let mut g = NetLearner::new(experiment_learner("fetch-pick-and-place", None), 0).unwrap();
    let wrong_dims = set(&[(vec![0.0; 28], Action::Continuous(vec![0.0; 3]))]);
    let err = g.update(&wrong_dims, &mut rng(0)).unwrap_err().to_string();
    assert!(err.contains("4 finite continuous values"), "{err}");
    let mut c = experiment_learner("lunar-lander", None);
    c.training.learning_rate = -1.0;
    let err = NetLearner::new(c, 0).unwrap_err().to_string();
    assert!(err.contains("training.learning_rate") && err.contains("-1"), "{err}");
}

#[test]
fn mse_head_has_no_log_variance_and_plain_rates() {
    let mut l = NetLearner::new(experiment_learner("fetch-pick-and-place", None), 0).unwrap();
    assert!(matches!(
        l.config().head,
        HeadConfig::Gaussian {
            loss: GaussianLoss::Mse,
            ..
        }
    ));
    let rates = l.drop_rates();
    assert_eq!(rates.len(), 3, "{rates:?}");
    assert!(rates.iter().all(|r| r.rate == 0.05));
    // Fixed rates are not learned, so an update reports none.
    let data = set(&[(vec![0.1; 28], Action::Continuous(vec![0.5, -0.5, 0.0, 1.0]))]);
    assert!(l.update(&data, &mut rng(2)).unwrap().dropout_rates.is_empty());
    let obs = Observation::vector(vec![0.1; 28]);
    let Committee::Gaussian(g) = l.committee(&[&obs], &mut rng(1)).unwrap() else {
        panic!("gaussian committee expected")
    };
    assert!(g.log_vars(0).is_none());
    assert_eq!((g.members(), g.dims()), (32, 4));
    let Action::Continuous(a) = l.act(&obs).unwrap() else {
        panic!("continuous action expected")
    };
    assert!(a.iter().all(|x| x.abs() <= 1.0));
}

#[test]
fn cnn_trunk_trains_and_predicts_on_stacked_frames() {
    let mut config = experiment_learner("invaders-pixels", None);
    config.obs_shape = vec![2, 36, 36];
    config.trunk = il_nets::TrunkConfig::NatureCnn { hidden: vec![32] };
    config.committee_passes = 4;
    config.training.epochs = 2;
    let frame = |v: u8| -> std::sync::Arc<[u8]> { vec![v; 36 * 36].into() };
    let obs = |a: u8, b: u8| Observation::stacked_frames(vec![frame(a), frame(b)], 36, 36).unwrap();
    let mut data = LabelledSet::new();
    for i in 0..8u8 {
        data.push(
            obs(i * 30, 255 - i * 30),
            Action::Discrete(usize::from(i % 6)),
            Driver::Expert,
            0,
        );
    }
    let mut l = NetLearner::new(config, 3).unwrap();
    let stats = l.update(&data, &mut rng(1)).unwrap();
    assert_eq!(stats.steps, 2);
    let o = obs(10, 20);
    assert!(matches!(l.act(&o).unwrap(), Action::Discrete(a) if a < 6));
    let c = l.committee(&[&o, &o], &mut rng(2)).unwrap();
    assert_eq!(probs(&c).members(), 4);
    let flat = Observation::vector(vec![0.0; 2 * 36 * 36]);
    let err = l.act(&flat).unwrap_err().to_string();
    assert!(err.contains("[2, 36, 36]"), "{err}");
}
