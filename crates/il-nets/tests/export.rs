//! The safetensors export holds what the learner computes: an MLP rebuilt from the file alone,
//! by the layout its docs give, predicts what the learner predicts.

mod common;

use common::{rings, rng, set};
use il_core::{Action, Learner, Observation};
use il_nets::{CONFIG_KEY, NetConfig, NetLearner};
use safetensors::SafeTensors;

/// `name`'s values and shape from the file.
fn tensor(file: &SafeTensors<'_>, name: &str) -> (Vec<f64>, Vec<usize>) {
    let t = file.tensor(name).unwrap_or_else(|e| panic!("{name}: {e}"));
    let v = t
        .data()
        .chunks_exact(4)
        .map(|b| f64::from(f32::from_le_bytes(b.try_into().unwrap())))
        .collect();
    (v, t.shape().to_vec())
}

/// `x W + b` with `W` `[in, out]` as the file lays it out.
fn dense(file: &SafeTensors<'_>, layer: &str, x: &[f64]) -> Vec<f64> {
    let (w, shape) = tensor(file, &format!("{layer}.weight"));
    let (b, _) = tensor(file, &format!("{layer}.bias"));
    let (inputs, outputs) = (shape[0], shape[1]);
    assert_eq!(x.len(), inputs, "{layer}");
    (0..outputs)
        .map(|o| b[o] + (0..inputs).map(|i| x[i] * w[i * outputs + o]).sum::<f64>())
        .collect()
}

/// The net's deterministic output for `x` from the file alone: logits or pre-tanh means.
fn forward(file: &SafeTensors<'_>, hidden_layers: usize, x: &[f64]) -> Vec<f64> {
    let mut h = x.to_vec();
    for i in 0..hidden_layers {
        h = dense(file, &format!("trunk.{i}"), &h)
            .into_iter()
            .map(|v| v.max(0.0))
            .collect();
    }
    dense(file, "head", &h)
}

#[test]
fn a_categorical_mlp_rebuilt_from_its_file_picks_the_learners_actions() {
    let config = NetConfig::categorical(2, 3, vec![32, 16]);
    let mut learner = NetLearner::new(config.clone(), 4).unwrap();
    learner.update(&set(&rings(300, 1)), &mut rng(2)).unwrap();
    let bytes = learner.to_safetensors().unwrap();
    let file = SafeTensors::deserialize(&bytes).unwrap();
    let (_, metadata) = SafeTensors::read_metadata(&bytes).unwrap();
    let stored: NetConfig =
        serde_json::from_str(metadata.metadata().as_ref().unwrap().get(CONFIG_KEY).unwrap()).unwrap();
    assert_eq!(stored, config);
    for (x, _) in rings(100, 9) {
        let obs = Observation::vector(x.clone());
        let logits = forward(&file, 2, &x.iter().map(|&v| f64::from(v)).collect::<Vec<_>>());
        let best = (1..3).fold(0, |b, i| if logits[i] > logits[b] { i } else { b });
        assert_eq!(learner.act_eval(&obs).unwrap(), Action::Discrete(best), "at {x:?}");
        // The probabilities agree too.
        let z: f64 = logits.iter().map(|l| (l - logits[best]).exp()).sum();
        let p = learner.predict(&[&obs]).unwrap().values;
        for c in 0..3 {
            let want = (logits[c] - logits[best]).exp() / z;
            assert!(
                (f64::from(p[c]) - want).abs() < 1e-5,
                "class {c} at {x:?}: {} vs {want}",
                p[c]
            );
        }
    }
}

#[test]
fn a_heteroscedastic_gaussian_export_holds_its_means_log_variances_and_rates() {
    let mut config = NetConfig::gaussian(3, vec![2.0, 0.5], vec![16]);
    config.eval_passes = Some(0);
    let learner = NetLearner::new(config, 6).unwrap();
    let bytes = learner.to_safetensors().unwrap();
    let file = SafeTensors::deserialize(&bytes).unwrap();
    let mut names: Vec<String> = file.names().into_iter().map(|s| s.to_string()).collect();
    names.sort();
    assert_eq!(
        names,
        [
            "head.bias",
            "head.drop_rate",
            "head.weight",
            "log_var.bias",
            "log_var.drop_rate",
            "log_var.weight",
            "trunk.0.bias",
            "trunk.0.drop_rate",
            "trunk.0.weight"
        ]
    );
    let x = [0.3, -0.7, 0.1];
    let obs = Observation::vector(x.iter().map(|&v| v as f32).collect());
    let p = learner.predict(&[&obs]).unwrap();
    let out = forward(&file, 1, &x);
    for (d, max) in [2.0, 0.5].iter().enumerate() {
        let mean = max * out[d].tanh();
        assert!((f64::from(p.values[d]) - mean).abs() < 1e-5, "mean {d}");
    }
    let (rate, _) = tensor(&file, "trunk.0.drop_rate");
    assert!((rate[0] - 0.1).abs() < 1e-6, "the initial concrete rate: {rate:?}");
}
