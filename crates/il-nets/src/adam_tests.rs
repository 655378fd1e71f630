//! The one-pass Adam (`adam.rs`) against burn's `ModuleOptimizer` with the settings the learners
//! had before it (`AdamConfig` with epsilon 1e-8, norm clipping): the same weights after every
//! step and the same saved state, bit for bit, on both backends, with clipping that scales and
//! without clipping; and its state read back from its own bytes, from burn's, and not from bytes
//! that lack a moment, nor applied to a net whose shapes it does not fit.

use burn::grad_clipping::GradientClippingConfig;
use burn::module::Module;
use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer};
use burn::tensor::{Bytes, Tensor};
use il_core::SeededRng;
use rand::{RngExt, SeedableRng};

use crate::adam::{Adam, clip_scale};
use crate::config::{Backend, DropoutConfig, GaussianLoss, HeadConfig, NetConfig, TrunkConfig};
use crate::learner::{NetLearner, tensor2};
use crate::net::{Net, Noise};

/// burn's optimiser as the learners built it before `adam.rs`.
fn burn_adam(clip: Option<f32>) -> ModuleOptimizer {
    AdamConfig::new()
        .with_epsilon(1e-8)
        .with_grad_clipping(clip.map(GradientClippingConfig::Norm))
        .init()
}

/// `bytes` written again with the tensors that `keep` keeps, in name order (burn lists the
/// optimiser's in hash-map order), and all of its scalars and metadata.
fn rewrite(bytes: Bytes, keep: impl Fn(&burn_pack::Tensor) -> bool) -> Bytes {
    let reader = burn_pack::Reader::from_bytes(bytes).unwrap();
    let scalars = reader.scalars().clone();
    let metadata = reader.metadata().clone();
    let tensors = reader.into_tensors().unwrap().into_iter().filter(|t| keep(t)).collect();
    let mut writer = burn_pack::Writer::new(tensors);
    for (key, value) in &scalars {
        writer = writer.with_scalar(key, *value);
    }
    for (key, value) in &metadata {
        writer = writer.with_metadata(key, value);
    }
    writer.into_bytes().unwrap()
}

fn weight_bytes(net: &Net) -> Vec<u8> {
    net.clone().into_record().into_bytes().unwrap().to_vec()
}

/// A random minibatch for `learner`: inputs in [-2, 2]; one-hot labels, or actions in [-1, 1] of
/// which a quarter are exactly -1 or 1, as the scripted experts label.
fn batch(learner: &NetLearner, rows: usize, rng: &mut SeededRng) -> (Tensor<2>, Tensor<2>) {
    let inputs = learner.params().obs_len();
    let dims = learner.params().out_dim();
    let x: Vec<f32> = (0..rows * inputs).map(|_| rng.random_range(-2.0..2.0)).collect();
    let y: Vec<f32> = match learner.config().head {
        HeadConfig::Categorical { classes } => (0..rows)
            .flat_map(|_| {
                let class = rng.random_range(0..classes);
                (0..classes).map(move |c| if c == class { 1.0 } else { 0.0 })
            })
            .collect(),
        HeadConfig::Gaussian { .. } => (0..rows * dims)
            .map(|_| match rng.random_range(0..8) {
                0 => -1.0,
                1 => 1.0,
                _ => rng.random_range(-1.0..1.0),
            })
            .collect(),
    };
    (
        tensor2(x, rows, inputs, &learner.device),
        tensor2(y, rows, dims, &learner.device),
    )
}

/// Trains one net twice from the same weights on the same minibatches and noise, once with burn's
/// optimiser and once with ours, checking after each step that the weights agree bit for bit.
fn train_both(config: NetConfig, steps: usize) -> (ModuleOptimizer, Adam) {
    let clip = config.training.grad_clip_norm;
    let lr = config.training.learning_rate;
    let learner = NetLearner::new(config, 11).unwrap();
    let (mut burn, mut ours) = (burn_adam(clip), Adam::new(clip));
    let (mut a, mut b) = (learner.model.clone(), learner.model.clone());
    let mut rng = SeededRng::seed_from_u64(3);
    for step in 0..steps {
        let rows = 5 + step;
        let (x, y) = batch(&learner, rows, &mut rng);
        let noise = learner.sample_noise(rows, &mut rng, true);
        let grads = |net: &Net| {
            let loss = learner.loss(net, x.clone(), y.clone(), noise.clone(), 200);
            GradientsParams::from_grads(loss.backward(), net)
        };
        let (grads_a, grads_b) = (grads(&a), grads(&b));
        a = burn.step(lr, a, grads_a);
        b = ours.step(lr, b, grads_b);
        assert_eq!(weight_bytes(&a), weight_bytes(&b), "the weights after step {step}");
        assert_ne!(
            weight_bytes(&a),
            weight_bytes(&learner.model),
            "step {step} changed nothing"
        );
    }
    (burn, ours)
}

/// The Fetch learner (concrete dropout, heteroscedastic head, clipping at 50), smaller.
fn fetch_like(backend: Backend) -> NetConfig {
    let mut config = NetConfig::gaussian(6, vec![1.0; 3], vec![24, 20]);
    config.backend = backend;
    config
}

/// LunarLander's learner (categorical, MC dropout), without clipping.
fn lunar_lander_like(backend: Backend) -> NetConfig {
    let mut config = NetConfig::categorical(8, 4, vec![16, 16, 16]);
    config.training.grad_clip_norm = None;
    config.backend = backend;
    config
}

/// An MSE learner whose every gradient is clipped (norm 1e-3).
fn clipped_mse(backend: Backend) -> NetConfig {
    let mut config = NetConfig::gaussian(6, vec![2.0, 0.5], vec![12]);
    config.head = HeadConfig::Gaussian {
        max_action: vec![2.0, 0.5],
        loss: GaussianLoss::Mse,
        log_var_min: None,
    };
    config.dropout = DropoutConfig::Mc { rate: 0.05 };
    config.training.grad_clip_norm = Some(1e-3);
    config.training.l2 = 1e-5;
    config.backend = backend;
    config
}

/// The backends this build has.
fn backends() -> Vec<Backend> {
    [
        #[cfg(feature = "flex")]
        Backend::Flex,
        #[cfg(feature = "ndarray")]
        Backend::NdArray,
    ]
    .into()
}

#[test]
fn adam_steps_give_burns_weights_bit_for_bit() {
    for backend in backends() {
        for config in [fetch_like(backend), lunar_lander_like(backend), clipped_mse(backend)] {
            train_both(config, 6);
        }
    }
}

#[test]
fn the_saved_state_is_burns_byte_for_byte_and_reads_back() {
    for config in [fetch_like(Backend::default()), lunar_lander_like(Backend::default())] {
        let clip = config.training.grad_clip_norm;
        let (burn, ours) = train_both(config, 4);
        let burn_bytes = burn.into_bytes().unwrap();
        let ours_bytes = ours.to_pack().unwrap();
        assert_eq!(
            rewrite(burn_bytes.clone(), |_| true).to_vec(),
            ours_bytes.to_vec(),
            "the packs differ"
        );
        assert_eq!(
            Adam::from_pack(clip, burn_bytes).unwrap(),
            ours,
            "burn's pack read back"
        );
        assert_eq!(Adam::from_pack(clip, ours_bytes).unwrap(), ours, "our pack read back");
    }
}

#[test]
fn clipping_at_1e_3_scales_these_gradients() {
    // So that `clipped_mse` above checks the scaled path and not only the factor 1.
    let learner = NetLearner::new(clipped_mse(Backend::default()), 11).unwrap();
    let (x, y) = batch(&learner, 5, &mut SeededRng::seed_from_u64(3));
    let loss = learner.loss(&learner.model, x, y, Noise::default(), 200);
    let mut grads = GradientsParams::from_grads(loss.backward(), &learner.model);
    let head = learner.model.head.weight.id;
    let scale = clip_scale(&grads.remove::<2>(head).unwrap(), 1e-3);
    assert!(scale > 0.0 && scale < 1.0, "scale {scale}");
}

#[test]
fn a_pack_without_a_moment_is_refused_naming_it() {
    let (_, ours) = train_both(lunar_lander_like(Backend::default()), 2);
    let bytes = rewrite(ours.to_pack().unwrap(), |t| t.name != "3.momentum.moment_2");
    let err = Adam::from_pack(None, bytes).unwrap_err();
    assert!(err.contains("3.momentum.moment_2"), "{err}");
}

#[test]
fn a_state_is_checked_against_the_net_it_is_loaded_for() {
    let config = lunar_lander_like(Backend::default());
    let (_, ours) = train_both(config.clone(), 2);
    assert_eq!(ours.check_fits(&NetLearner::new(config, 0).unwrap().model), Ok(()));
    let mut wider = lunar_lander_like(Backend::default());
    wider.trunk = TrunkConfig::Mlp {
        hidden: vec![16, 17, 16],
    };
    let err = ours.check_fits(&NetLearner::new(wider, 0).unwrap().model).unwrap_err();
    assert!(err.contains("trunk.1.weight") && err.contains("[16, 17]"), "{err}");
    let mut shallower = lunar_lander_like(Backend::default());
    shallower.trunk = TrunkConfig::Mlp { hidden: vec![16] };
    let err = ours
        .check_fits(&NetLearner::new(shallower, 0).unwrap().model)
        .unwrap_err();
    // Its parameter 3 is the head's kernel.
    assert!(err.contains("[16, 4]"), "{err}");
}
