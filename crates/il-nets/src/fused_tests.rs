//! The plain-buffer update of the dense concrete-dropout learners (`fused.rs`) against burn's
//! graph: the loss and every gradient of one minibatch, and whole updates with Adam.

use std::collections::BTreeMap;

use burn::optim::GradientsParams;
use burn::tensor::Tensor;
use il_core::{Action, Check, Driver, LabelledSet, Observation, Policy, SeededRng};
use rand::{RngExt, SeedableRng};

use crate::config::{DropoutConfig, GaussianLoss, HeadConfig, NetConfig};
use crate::fused::{self, Fused};
use crate::learner::{NetLearner, tensor2, to_vec};

/// The Fetch learner, smaller: concrete dropout on every dense layer, the heteroscedastic loss
/// with the bounded log-variance, clipping at 50.
fn fetch_like() -> NetConfig {
    NetConfig::gaussian(6, vec![1.0, 0.5, 2.0], vec![24, 20])
}

/// The learners the update applies to, each with a name.
pub(crate) fn cases() -> Vec<(&'static str, NetConfig)> {
    let mut unbounded = fetch_like();
    unbounded.head = HeadConfig::Gaussian {
        max_action: vec![1.0, 0.5, 2.0],
        loss: GaussianLoss::Heteroscedastic,
        log_var_min: None,
    };
    let mut mse = fetch_like();
    mse.head = HeadConfig::Gaussian {
        max_action: vec![1.0, 0.5, 2.0],
        loss: GaussianLoss::Mse,
        log_var_min: None,
    };
    mse.training.l2 = 1e-3;
    mse.training.grad_clip_norm = Some(1e-2);
    let mut tiny_rates = fetch_like();
    tiny_rates.dropout = DropoutConfig::Concrete {
        init_rate: 1e-6,
        temperature: 0.1,
        length_scale: 0.3,
        eps: crate::DEFAULT_CONCRETE_EPS,
    };
    // LunarLander's learner, smaller: MC dropout, summed cross-entropy, L2, clipping.
    let mut categorical = NetConfig::categorical(6, 3, vec![24, 20]);
    categorical.training.l2 = 1e-2;
    categorical.training.grad_clip_norm = Some(10.0);
    let mut categorical_plain = NetConfig::categorical(6, 3, vec![24]);
    categorical_plain.dropout = DropoutConfig::None;
    // The Fetch references' MSE learner: MC dropout, L2, clipping.
    let mut mse_mc = mse.clone();
    mse_mc.dropout = DropoutConfig::Mc { rate: 0.2 };
    vec![
        ("fetch-like", fetch_like()),
        ("unbounded log-variance", unbounded),
        ("mse, l2, clipped", mse),
        ("rates near eps", tiny_rates),
        ("categorical, mc dropout, l2, clipped", categorical),
        ("categorical, one layer, no dropout", categorical_plain),
        ("mse, mc dropout", mse_mc),
    ]
}

fn discrete(learner: &NetLearner) -> bool {
    matches!(learner.config().head, HeadConfig::Categorical { .. })
}

/// A minibatch: inputs in [-2, 2]; one-hot classes, or actions in [-1, 1] of which a quarter are
/// exactly -1 or 1, as the scripted experts label.
fn batch(learner: &NetLearner, rows: usize, rng: &mut SeededRng) -> (Vec<f32>, Vec<f32>) {
    let (inputs, dims) = (learner.params().obs_len(), learner.params().out_dim());
    let x = (0..rows * inputs).map(|_| rng.random_range(-2.0..2.0)).collect();
    if discrete(learner) {
        let mut y = vec![0.0; rows * dims];
        for row in y.chunks_mut(dims) {
            row[rng.random_range(0..dims)] = 1.0;
        }
        return (x, y);
    }
    let y = (0..rows * dims)
        .map(|_| match rng.random_range(0..8) {
            0 => -1.0,
            1 => 1.0,
            _ => rng.random_range(-1.0..1.0),
        })
        .collect();
    (x, y)
}

/// `got` within `rel` of `want`'s largest magnitude (and a floor of 1e-7), element by element.
pub(crate) fn assert_close(got: &[f32], want: &[f32], rel: f32, what: &str) {
    assert_eq!(got.len(), want.len(), "{what}: lengths");
    let scale = want.iter().fold(0.0f32, |m, v| m.max(v.abs())).max(1e-7);
    for (i, (g, w)) in got.iter().zip(want).enumerate() {
        assert!(
            (g - w).abs() <= rel * scale,
            "{what}[{i}]: {g} against {w} (largest magnitude {scale})"
        );
    }
}

#[test]
fn the_learners_it_applies_to_are_the_mlps_on_flex() {
    let applies = |config: NetConfig| fused::loss_settings(&config.check().unwrap()).is_some();
    for (name, config) in cases() {
        assert!(applies(config), "{name}");
    }
    let mut cnn = NetConfig::categorical(0, 6, vec![]);
    cnn.obs_shape = vec![4, 84, 84];
    cnn.trunk = crate::config::TrunkConfig::NatureCnn { hidden: vec![32] };
    assert!(!applies(cnn));
    #[cfg(feature = "ndarray")]
    {
        let mut ndarray = fetch_like();
        ndarray.backend = crate::config::Backend::NdArray;
        assert!(!applies(ndarray));
    }
}

/// How far a rate logit's gradient (and Adam's moments of it) may be from the graph's. burn
/// differentiates the regulariser's `q ln q` (`q = sigmoid(-a)`) through `q (1 - q)`, whose
/// `1 - q` keeps only about `6e-8 / p` of its digits in f32 when the rate `p` is small: at
/// `p = 1e-6` the graph's gradient is off by up to several tenths of a percent. Ours uses
/// `d/da (p ln p + q ln q) = p q a`, which has no such cancellation.
const RATE_LOGIT_REL: f32 = 1e-2;

#[test]
fn one_minibatchs_loss_and_every_gradient_are_the_graphs() {
    for (name, config) in cases() {
        let learner = NetLearner::new(config, 5).unwrap();
        let mut rng = SeededRng::seed_from_u64(2);
        // Three minibatches, the rates moved off their initial value in between.
        for (step, rows) in [7usize, 32, 1].into_iter().enumerate() {
            let what = format!("{name}, minibatch {step}");
            let (x, y) = batch(&learner, rows, &mut rng);
            let noise = learner.sample_noise(rows, &mut rng, true);
            let (d, dims) = (learner.params().obs_len(), learner.params().out_dim());
            let loss = learner.loss(
                &learner.model,
                tensor2(x.clone(), rows, d, &learner.device),
                tensor2(y.clone(), rows, dims, &learner.device),
                noise.clone(),
                40,
            );
            let want_loss = to_vec(loss.clone())[0];
            let grads = GradientsParams::from_grads(loss.backward(), &learner.model);

            let mut plain = Fused::from_net(&learner.model, fused::loss_settings(learner.params()).unwrap());
            let got_loss = plain.loss_and_gradient(&x, &y, rows, &noise.sites, 40);
            assert_close(&[got_loss], &[want_loss], 1e-5, &format!("{what}: loss"));
            let got = plain.gradients();
            let mut checked = 0;
            for (i, layer) in learner.model.dense().enumerate() {
                let layer_name = learner.model.dense_name(i);
                let rate = layer.p_logit.as_ref().map(|p| (p.id, "rate logit"));
                for (id, part) in [(layer.weight.id, "weight"), (layer.bias.id, "bias")]
                    .into_iter()
                    .chain(rate)
                {
                    let want: Tensor<2> = grads.get::<2>(id).expect("every parameter has a gradient");
                    let rel = if part == "rate logit" { RATE_LOGIT_REL } else { 1e-4 };
                    assert_close(
                        &got[&id.val()],
                        &to_vec(want),
                        rel,
                        &format!("{what}: {layer_name} {part}"),
                    );
                    checked += 1;
                }
            }
            assert_eq!(checked, got.len(), "{what}: every parameter checked");
        }
    }
}

/// `count` labelled states of `learner`'s shapes, drawn from `seed`.
pub(crate) fn labelled(learner: &NetLearner, count: usize, seed: u64) -> LabelledSet {
    let mut rng = SeededRng::seed_from_u64(seed);
    let (x, y) = batch(learner, count, &mut rng);
    let (d, dims) = (learner.params().obs_len(), learner.params().out_dim());
    let mut data = LabelledSet::new();
    for i in 0..count {
        let row = &y[i * dims..(i + 1) * dims];
        let action = if discrete(learner) {
            Action::Discrete(row.iter().position(|&v| v == 1.0).unwrap())
        } else {
            Action::Continuous(row.to_vec())
        };
        data.push(
            Observation::vector(x[i * d..(i + 1) * d].to_vec()),
            action,
            Driver::Learner,
            0,
        );
    }
    data
}

fn weights(learner: &NetLearner) -> BTreeMap<String, Vec<f32>> {
    let mut out = BTreeMap::new();
    for (i, layer) in learner.model.dense().enumerate() {
        let name = learner.model.dense_name(i);
        out.insert(format!("{name}.weight"), to_vec(layer.weight.val()));
        out.insert(format!("{name}.bias"), to_vec(layer.bias.val()));
        if let Some(p) = &layer.p_logit {
            out.insert(format!("{name}.p_logit"), to_vec(p.val()));
        }
    }
    out
}

#[test]
fn whole_updates_give_the_graphs_weights_adam_state_and_statistics() {
    for (name, mut config) in cases() {
        config.training.epochs = 2;
        let mut ours = NetLearner::new(config.clone(), 9).unwrap();
        let mut graph = NetLearner::new(config, 9).unwrap();
        // Two updates (the second warm-started, with Adam's moments), 45 states: minibatches of
        // 32 and 13.
        for update in 0..2 {
            let what = format!("{name}, update {update}");
            let data = labelled(&ours, 45, 100 + update);
            let a = ours
                .train_with(&data, &mut SeededRng::seed_from_u64(update), true)
                .unwrap();
            let b = graph
                .train_with(&data, &mut SeededRng::seed_from_u64(update), false)
                .unwrap();
            assert_eq!(a.steps, b.steps, "{what}: steps");
            assert_close(
                &[a.loss.unwrap() as f32],
                &[b.loss.unwrap() as f32],
                1e-4,
                &format!("{what}: loss"),
            );
            let rates = |s: &il_core::UpdateStats| s.dropout_rates.iter().map(|&r| r as f32).collect::<Vec<_>>();
            assert_close(&rates(&a), &rates(&b), 1e-4, &format!("{what}: rates"));
            let (wa, wb) = (weights(&ours), weights(&graph));
            for (param, want) in &wb {
                assert_close(&wa[param], want, 1e-4, &format!("{what}: {param}"));
            }
            assert_ne!(
                weights(&NetLearner::new(ours.config().clone(), 9).unwrap()),
                wa,
                "{what}: trained"
            );
            let (ea, eb) = (ours.optim.entries(), graph.optim.entries());
            assert_eq!(ea.len(), eb.len(), "{what}: Adam's parameters");
            for (x, y) in ea.iter().zip(&eb) {
                assert_eq!(
                    (x.0, &x.1, &x.2, x.3),
                    (y.0, &y.1, &y.2, y.3),
                    "{what}: Adam's state names"
                );
                let rel = if x.1.ends_with("p_logit") { RATE_LOGIT_REL } else { 1e-3 };
                assert_close(x.4, y.4, rel, &format!("{what}: {} first moment", x.1));
                assert_close(x.5, y.5, 2.0 * rel, &format!("{what}: {} second moment", x.1));
            }
            // Predictions read the trained weights.
            let obs = Observation::vector(vec![0.3; 6]);
            let (pa, pb) = (ours.predict(&[&obs]).unwrap(), graph.predict(&[&obs]).unwrap());
            assert_close(&pa.values, &pb.values, 1e-4, &format!("{what}: predictions"));
        }
    }
}

#[test]
fn the_same_seed_gives_the_same_update_bit_for_bit() {
    let run = || {
        let mut learner = NetLearner::new(fetch_like(), 4).unwrap();
        let data = labelled(&learner, 40, 8);
        let stats = learner.train(&data, &mut SeededRng::seed_from_u64(1)).unwrap();
        (weights(&learner), stats.loss)
    };
    assert_eq!(run(), run());
}

#[test]
fn the_lane_sums_add_element_i_into_lane_i_mod_8() {
    // The order the committed runs' bits were computed in.
    let reference = |values: &mut dyn Iterator<Item = f32>| {
        let mut lanes = [0.0f32; 8];
        for (i, v) in values.enumerate() {
            lanes[i % 8] += v;
        }
        let [a, b, c, d, e, f, g, h] = lanes;
        ((a + b) + (c + d)) + ((e + f) + (g + h))
    };
    let mut rng = SeededRng::seed_from_u64(3);
    for len in [0, 1, 7, 8, 9, 65_541] {
        let v: Vec<f32> = (0..3 * len).map(|_| rng.random::<f32>() * 2.0 - 1.0).collect();
        let (a, rest) = v.split_at(len);
        let (b, c) = rest.split_at(len);
        let squares = reference(&mut a.iter().map(|x| x * x));
        assert_eq!(
            fused::sum_of_squares(a).to_bits(),
            squares.to_bits(),
            "squares of {len}"
        );
        let pair = fused::sums_of_squares(&[a, &b[..len.min(3)], b]);
        let squares_b = reference(&mut b.iter().map(|x| x * x));
        assert_eq!(pair[0].to_bits(), squares.to_bits(), "squares of {len}, beside another");
        assert_eq!(pair[2].to_bits(), squares_b.to_bits(), "the other's of {len}");
        let products = reference(&mut a.iter().zip(b).zip(c).map(|((x, y), z)| x * y * z));
        assert_eq!(
            fused::sum_of_products(a, b, c).to_bits(),
            products.to_bits(),
            "products of {len}"
        );
    }
}

#[test]
fn every_simd_width_gives_the_same_bits() {
    // Training (plain buffers and burn's graph) and a committee, each run with the loops as built
    // and in every wider copy this CPU has (AVX2, AVX-512). On a CPU without them all runs are the
    // baseline build.
    use crate::cpu::{Width, capped, widest};
    let widths: Vec<Width> = [Width::Avx2, Width::Avx512]
        .into_iter()
        .filter(|w| *w <= widest())
        .collect();
    for (name, config) in cases() {
        for plain in [true, false] {
            let run = || {
                let mut learner = NetLearner::new(config.clone(), 4).unwrap();
                let data = labelled(&learner, 45, 8);
                let stats = learner
                    .train_with(&data, &mut SeededRng::seed_from_u64(1), plain)
                    .unwrap();
                let states: Vec<Observation> = (0..3).map(|i| Observation::vector(vec![0.2 * i as f32; 6])).collect();
                let refs: Vec<&Observation> = states.iter().collect();
                let committee = learner
                    .predict_committee(&refs, &mut SeededRng::seed_from_u64(2))
                    .unwrap();
                let actions: Vec<_> = states.iter().map(|s| learner.act(s).unwrap()).collect();
                (weights(&learner), stats.loss.map(f64::to_bits), committee, actions)
            };
            let baseline = capped(Width::Baseline, run);
            for &width in &widths {
                assert!(
                    capped(width, run) == baseline,
                    "{name}, plain buffers {plain}, {width:?}"
                );
            }
        }
    }
}
