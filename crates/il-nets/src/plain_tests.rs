//! The plain-buffer predictions of the MLPs on flex (`plain.rs`) against burn's: committees,
//! greedy actions and the deterministic net, after updates and after a load; the concrete-dropout
//! learners' bit for bit.

use il_core::{Action, Committee, Learner, Observation, Policy, SeededRng};
use rand::{RngExt, SeedableRng};

#[cfg(feature = "ndarray")]
use crate::config::Backend;
use crate::config::{DropoutConfig, NetConfig};
use crate::fused_tests::{assert_close, cases, labelled};
use crate::learner::NetLearner;
use crate::plain::Products;

/// The learners that predict on plain buffers (every case of `fused_tests::cases`), each with a
/// name.
fn plain_cases() -> Vec<(&'static str, NetConfig)> {
    let cases = cases();
    let concrete = cases
        .iter()
        .filter(|(_, c)| matches!(c.dropout, DropoutConfig::Concrete { .. }))
        .count();
    assert!(
        concrete >= 3 && cases.len() - concrete >= 3,
        "Gaussian with concrete dropout; categorical and Gaussian, with MC dropout and without"
    );
    cases
}

/// `ours` against `want`: the same bits where the learner multiplies as burn-flex does, else
/// within `1e-4` of the largest magnitude (faer's products round differently).
fn assert_agree(products: Products, ours: &[f32], want: &[f32], what: &str) {
    match products {
        Products::BurnFlex => {
            let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(ours.len(), want.len(), "{what}: lengths");
            if let Some(i) = (0..ours.len()).find(|&i| ours[i].to_bits() != want[i].to_bits()) {
                panic!("{what}[{i}]: {} against burn's {}, not the same bits", ours[i], want[i]);
            }
            assert_eq!(bits(ours), bits(want), "{what}");
        }
        Products::Faer => assert_close(ours, want, 1e-4, what),
    }
}

fn products(learner: &NetLearner) -> Products {
    learner
        .plain
        .as_ref()
        .expect("the learner predicts on plain buffers")
        .products
}

/// A learner of `config` after one update, and a twin that predicts through burn.
fn trained_pair(config: &crate::NetConfig) -> (NetLearner, NetLearner) {
    let train = || {
        let mut learner = NetLearner::new(config.clone(), 5).unwrap();
        let data = labelled(&learner, 45, 3);
        learner.update(&data, &mut SeededRng::seed_from_u64(1)).unwrap();
        learner
    };
    let (plain, mut burn) = (train(), train());
    assert!(plain.plain.is_some(), "the learner predicts on plain buffers");
    burn.plain = None;
    (plain, burn)
}

fn states(count: usize, dim: usize, seed: u64) -> Vec<Observation> {
    let mut rng = SeededRng::seed_from_u64(seed);
    (0..count)
        .map(|_| Observation::vector((0..dim).map(|_| rng.random_range(-2.0..2.0)).collect()))
        .collect()
}

/// Every member's outputs for every state, in order (probabilities, or means then log-variances).
fn outputs(c: Committee) -> Vec<f32> {
    match c {
        Committee::Categorical(c) => (0..c.states()).flat_map(|s| c.state(s).to_vec()).collect(),
        Committee::Gaussian(g) => {
            let mut v: Vec<f32> = (0..g.states()).flat_map(|s| g.means(s).to_vec()).collect();
            v.extend((0..g.states()).flat_map(|s| g.log_vars(s).map(<[f32]>::to_vec).unwrap_or_default()));
            v
        }
    }
}

fn values(a: Action) -> Vec<f32> {
    match a {
        Action::Discrete(i) => vec![i as f32],
        Action::Continuous(v) => v,
    }
}

#[test]
fn committees_are_burns_from_the_same_draws() {
    // 300 states x 32 passes: two chunks of at most 8,192 rows, as burn's path splits them.
    let obs = states(300, 6, 7);
    let refs: Vec<&Observation> = obs.iter().collect();
    for (name, config) in plain_cases() {
        let (mut plain, mut burn) = trained_pair(&config);
        let ours = outputs(plain.committee(&refs, &mut SeededRng::seed_from_u64(11)).unwrap());
        let want = outputs(burn.committee(&refs, &mut SeededRng::seed_from_u64(11)).unwrap());
        assert_agree(products(&plain), &ours, &want, &format!("{name}: committee"));
    }
}

#[test]
fn greedy_actions_and_the_deterministic_net_are_burns() {
    let obs = states(6, 6, 8);
    for (name, config) in plain_cases() {
        let (mut plain, mut burn) = trained_pair(&config);
        let kind = products(&plain);
        let agree = |a: &[f32], b: &[f32], what: &str| assert_agree(kind, a, b, what);
        for (i, o) in obs.iter().enumerate() {
            let what = format!("{name}, state {i}");
            let (a, b) = (plain.act(o).unwrap(), burn.act(o).unwrap());
            agree(&values(a), &values(b), &format!("{what}: roll-out action"));
            let (a, b) = (plain.act_eval(o).unwrap(), burn.act_eval(o).unwrap());
            agree(&values(a), &values(b), &format!("{what}: evaluation action"));
            let (a, b) = (plain.predict(&[o]).unwrap(), burn.predict(&[o]).unwrap());
            agree(&a.values, &b.values, &format!("{what}: deterministic outputs"));
            assert_eq!(a.log_vars.is_some(), b.log_vars.is_some(), "{what}: log-variances");
            if let (Some(a), Some(b)) = (a.log_vars, b.log_vars) {
                agree(&a, &b, &format!("{what}: deterministic log-variances"));
            }
        }
    }
}

#[test]
fn predictions_follow_every_update_and_a_load() {
    let obs = states(5, 6, 9);
    let refs: Vec<&Observation> = obs.iter().collect();
    for (name, config) in plain_cases() {
        let (mut learner, _) = trained_pair(&config);
        let before = learner.predict(&refs).unwrap().values;
        learner
            .update(&labelled(&learner, 45, 4), &mut SeededRng::seed_from_u64(2))
            .unwrap();
        let after = learner.predict(&refs).unwrap().values;
        assert_ne!(before, after, "{name}: the second update moved the predictions");
        let dir = std::env::temp_dir().join(format!("il-nets-plain-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("learner.qenet");
        learner.save(&path).unwrap();
        let mut loaded = NetLearner::load(&path).unwrap();
        std::fs::remove_dir_all(&dir).unwrap();
        assert_eq!(
            loaded.predict(&refs).unwrap().values,
            after,
            "{name}: a loaded learner's predictions"
        );
        let committee = |l: &mut NetLearner| l.committee(&refs, &mut SeededRng::seed_from_u64(3)).unwrap();
        assert_eq!(
            committee(&mut loaded),
            committee(&mut learner),
            "{name}: a loaded learner's committee"
        );
    }
}

#[test]
fn the_fetch_learners_committees_and_actions_are_burns_bit_for_bit() {
    // The thesis's Fetch learner (28-256x3-4, concrete dropout, heteroscedastic): a committee of
    // 32 states x 32 passes (its products large enough for burn-flex to run them on every core),
    // roll-out actions of 32 passes and evaluation actions of one.
    let config: NetConfig =
        serde_json::from_value(il_experiments::learner("fetch-pick-and-place", Some("uncertainty")).unwrap()).unwrap();
    assert!(matches!(config.dropout, DropoutConfig::Concrete { .. }));
    let (mut plain, mut burn) = trained_pair(&config);
    assert_eq!(products(&plain), Products::BurnFlex);
    let obs = states(32, 28, 10);
    let refs: Vec<&Observation> = obs.iter().collect();
    let ours = outputs(plain.committee(&refs, &mut SeededRng::seed_from_u64(12)).unwrap());
    let want = outputs(burn.committee(&refs, &mut SeededRng::seed_from_u64(12)).unwrap());
    assert_agree(Products::BurnFlex, &ours, &want, "committee");
    for (i, o) in obs.iter().take(4).enumerate() {
        let (a, b) = (plain.act(o).unwrap(), burn.act(o).unwrap());
        assert_agree(
            Products::BurnFlex,
            &values(a),
            &values(b),
            &format!("state {i}: roll-out action"),
        );
        let (a, b) = (plain.act_eval(o).unwrap(), burn.act_eval(o).unwrap());
        assert_agree(
            Products::BurnFlex,
            &values(a),
            &values(b),
            &format!("state {i}: evaluation action"),
        );
    }
}

#[test]
fn every_mlp_on_flex_but_a_categorical_one_with_concrete_dropout_predicts_on_plain_buffers() {
    let plain = |config: NetConfig| NetLearner::new(config, 1).unwrap().plain.map(|p| p.products);
    for (name, config) in cases() {
        let concrete = matches!(config.dropout, DropoutConfig::Concrete { .. });
        let want = if concrete { Products::BurnFlex } else { Products::Faer };
        assert_eq!(plain(config.clone()), Some(want), "{name}");
        #[cfg(feature = "ndarray")]
        {
            let mut ndarray = config;
            ndarray.backend = Backend::NdArray;
            assert_eq!(plain(ndarray), None, "{name} on ndarray predicts through burn");
        }
    }
    let mut categorical = NetConfig::categorical(6, 3, vec![24, 20]);
    categorical.dropout = DropoutConfig::Concrete {
        init_rate: 0.1,
        temperature: 0.1,
        length_scale: 1e-4,
        eps: crate::DEFAULT_CONCRETE_EPS,
    };
    assert_eq!(
        plain(categorical),
        None,
        "categorical with concrete dropout: burn's softmax"
    );
}
