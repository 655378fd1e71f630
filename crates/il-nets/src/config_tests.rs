//! The learner config's check: valid configs pass, each bad field is named with its value, and
//! a net too large for memory is refused.

use super::*;

/// The LunarLander learner of `data/experiments/lunar-lander/figure.json`, written out.
fn lunar() -> NetConfig {
    let mut c = NetConfig::categorical(8, 4, vec![16, 16, 16]);
    c.training.l2 = 1e-4;
    c
}

fn cnn() -> NetConfig {
    let mut c = NetConfig::categorical(0, 6, vec![]);
    c.obs_shape = vec![4, 84, 84];
    c.trunk = TrunkConfig::NatureCnn {
        hidden: vec![256, 256, 256],
    };
    c
}

fn check(config: NetConfig, field: &str, value: &str) {
    let e = config.check().unwrap_err();
    assert_eq!((e.field.as_str(), e.value.as_str()), (field, value), "{e}");
}

#[test]
fn valid_configs_check_and_the_cnn_output_side_is_the_nature_dqn_one() {
    for c in [
        lunar(),
        NetConfig::gaussian(28, vec![1.0; 4], vec![256, 256, 256]),
        cnn(),
    ] {
        c.check().unwrap();
    }
    assert_eq!(cnn_out_side(84), Some(7));
    assert_eq!(cnn_out_side(35), None);
}

#[test]
fn a_net_too_large_for_memory_is_refused_without_overflow() {
    // The Invaders CNN has about 1.9 million parameters, far below the bound.
    assert!(cnn().check().is_ok());
    let mut c = cnn();
    c.obs_shape = vec![2614334477566547, 84, 84]; // the product overflows u64
    check(c, "obs_shape", "[2614334477566547, 84, 84]");
    let mut c = lunar();
    c.trunk = TrunkConfig::Mlp {
        hidden: vec![16, 1 << 40, 16],
    };
    check(c, "trunk.hidden", "[16, 1099511627776, 16]");
    // 2^16 x 2^16 weights plus biases: just over 2^32.
    let mut c = lunar();
    c.trunk = TrunkConfig::Mlp {
        hidden: vec![1 << 16, 1 << 16],
    };
    check(c, "trunk.hidden", "[65536, 65536]");
    let mut c = lunar();
    c.trunk = TrunkConfig::Mlp {
        hidden: vec![1 << 15, 1 << 15],
    };
    assert!(c.check().is_ok(), "2^30 weights fit");
}

#[test]
fn bad_fields_are_named_with_their_values() {
    let mut c = lunar();
    c.dropout = DropoutConfig::Mc { rate: 1.0 };
    check(c, "dropout.rate", "1");
    let mut c = lunar();
    c.training.batch_size = 0;
    check(c, "training.batch_size", "0");
    let mut c = NetConfig::gaussian(28, vec![1.0; 4], vec![256]);
    c.head = HeadConfig::Gaussian {
        max_action: vec![1.0, f32::NAN],
        loss: GaussianLoss::Mse,
        log_var_min: None,
    };
    check(c, "head.max_action", "[1.0, NaN]");
    let mut c = cnn();
    c.obs_shape = vec![4, 20, 84];
    check(c, "obs_shape", "[4, 20, 84]");
    check(NetConfig::categorical(8, 1, vec![16]), "head.classes", "1");
    check(NetConfig::categorical(8, 4, vec![16, 0]), "trunk.hidden", "[16, 0]");
}

#[test]
fn errors_name_the_path_below_where_the_config_sits() {
    let mut c = lunar();
    c.training.epochs = 0;
    let e = c.check_at(&FieldPath::root().field("learner")).unwrap_err();
    assert_eq!(e.field, "learner.training.epochs");
}

#[test]
fn a_backend_left_out_of_the_build_names_its_feature() {
    for (backend, feature, compiled) in [
        (Backend::Flex, "flex", cfg!(feature = "flex")),
        (Backend::NdArray, "ndarray", cfg!(feature = "ndarray")),
    ] {
        let mut c = lunar();
        c.backend = backend;
        match c.check() {
            Ok(_) => assert!(compiled, "{feature}"),
            Err(e) => {
                assert!(!compiled, "{e}");
                assert!(
                    e.to_string()
                        .contains(&format!("enable the il-nets cargo feature `{feature}`")),
                    "{e}"
                );
            }
        }
    }
}

#[test]
fn json_round_trip_and_unknown_fields() {
    let c = NetConfig::gaussian(28, vec![1.0; 4], vec![256, 256, 256]);
    let json = serde_json::to_string(&c).unwrap();
    assert_eq!(serde_json::from_str::<NetConfig>(&json).unwrap(), c);
    let minimal = r#"{"obs_shape":[8],"trunk":{"kind":"mlp","hidden":[16]},"head":{"kind":"categorical","classes":4}}"#;
    let c: NetConfig = serde_json::from_str(minimal).unwrap();
    assert_eq!(c.dropout, DropoutConfig::Mc { rate: 0.05 });
    assert_eq!(c.committee_passes, 32);
    assert_eq!(c.training, TrainConfig::default());
    let typo = minimal.replace("\"classes\"", "\"clases\"");
    assert!(serde_json::from_str::<NetConfig>(&typo).is_err());
    let typo = minimal.replace("\"obs_shape\"", "\"obs_shap\"");
    assert!(serde_json::from_str::<NetConfig>(&typo).is_err());
}
