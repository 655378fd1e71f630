//! The plain-buffer predictions of the MLPs without concrete dropout (`plain.rs`) against
//! burn's: committees, greedy actions and the deterministic net, after updates and after a load.

use il_core::{Action, Committee, Learner, Observation, Policy, SeededRng};
use rand::{RngExt, SeedableRng};

use crate::config::DropoutConfig;
use crate::fused_tests::{assert_close, cases, labelled};
use crate::learner::NetLearner;

/// The learners that predict on plain buffers, each with a name.
fn plain_cases() -> Vec<(&'static str, crate::NetConfig)> {
    let cases: Vec<_> = cases()
        .into_iter()
        .filter(|(_, c)| !matches!(c.dropout, DropoutConfig::Concrete { .. }))
        .collect();
    assert!(
        cases.len() >= 3,
        "categorical and Gaussian, with MC dropout and without"
    );
    cases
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

fn states(count: usize, seed: u64) -> Vec<Observation> {
    let mut rng = SeededRng::seed_from_u64(seed);
    (0..count)
        .map(|_| Observation::vector((0..6).map(|_| rng.random_range(-2.0..2.0)).collect()))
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
    let obs = states(300, 7);
    let refs: Vec<&Observation> = obs.iter().collect();
    for (name, config) in plain_cases() {
        let (mut plain, mut burn) = trained_pair(&config);
        let ours = outputs(plain.committee(&refs, &mut SeededRng::seed_from_u64(11)).unwrap());
        let want = outputs(burn.committee(&refs, &mut SeededRng::seed_from_u64(11)).unwrap());
        assert_close(&ours, &want, 1e-4, &format!("{name}: committee"));
    }
}

#[test]
fn greedy_actions_and_the_deterministic_net_are_burns() {
    let obs = states(6, 8);
    for (name, config) in plain_cases() {
        let (mut plain, mut burn) = trained_pair(&config);
        for (i, o) in obs.iter().enumerate() {
            let what = format!("{name}, state {i}");
            let (a, b) = (plain.act(o).unwrap(), burn.act(o).unwrap());
            assert_close(&values(a), &values(b), 1e-4, &format!("{what}: roll-out action"));
            let (a, b) = (plain.act_eval(o).unwrap(), burn.act_eval(o).unwrap());
            assert_close(&values(a), &values(b), 1e-4, &format!("{what}: evaluation action"));
            let (a, b) = (plain.predict(&[o]).unwrap(), burn.predict(&[o]).unwrap());
            assert_close(&a.values, &b.values, 1e-4, &format!("{what}: deterministic outputs"));
            assert_eq!(a.log_vars.is_some(), b.log_vars.is_some(), "{what}: log-variances");
        }
    }
}

#[test]
fn predictions_follow_every_update_and_a_load() {
    let obs = states(5, 9);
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
fn the_concrete_dropout_learners_predict_through_burn() {
    for (name, config) in cases() {
        let concrete = matches!(config.dropout, DropoutConfig::Concrete { .. });
        let learner = NetLearner::new(config, 1).unwrap();
        assert_eq!(learner.plain.is_none(), concrete, "{name}");
    }
}
