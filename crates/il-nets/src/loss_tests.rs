//! Each term of the training loss, and gradient clipping, against values worked out by hand (or by
//! the scalar f64 formula written out beside the test), on nets whose every weight the test sets.
//!
//! The shapes are deliberately unequal (rows ≠ inputs ≠ hidden ≠ outputs) so that a sum over the
//! wrong axis, or a mean over the wrong count, changes the value.

use burn::module::Param;
use burn::tensor::{Tensor, TensorData};
use il_core::{Action, Driver, LabelledSet, Observation, SeededRng};
use rand::SeedableRng;

use crate::config::{DropoutConfig, GaussianLoss, HeadConfig, NetConfig};
use crate::learner::NetLearner;
use crate::net::{Dense, Noise};

fn param(values: &[f32], shape: [usize; 2], learner: &NetLearner) -> Param<Tensor<2>> {
    Param::from_data(TensorData::new(values.to_vec(), shape), &learner.device)
}

fn values(p: &Param<Tensor<2>>) -> Vec<f32> {
    p.val().into_data().try_to_vec::<f32>().unwrap()
}

/// Sets one dense layer's weight `[in, out]` (row-major) and bias `[out]`.
fn set_dense(layer: &mut Dense, weight: &[f32], bias: &[f32], learner_device: &NetLearner) {
    let out = bias.len();
    let input = weight.len() / out;
    layer.weight = param(weight, [input, out], learner_device);
    layer.bias = param(bias, [1, out], learner_device);
}

/// The loss of `learner` on rows `x` (`[rows, inputs]`) and targets `y` (`[rows, outputs]`),
/// without dropout noise, for a labelled set of `n_total` states.
fn loss_of(learner: &NetLearner, x: &[&[f32]], y: &[&[f32]], n_total: usize) -> f64 {
    let tensor = |rows: &[&[f32]]| {
        let cols = rows[0].len();
        let flat: Vec<f32> = rows.iter().flat_map(|r| r.iter().copied()).collect();
        Tensor::<2>::from_data(TensorData::new(flat, [rows.len(), cols]), &learner.device)
    };
    let loss = learner.loss(&learner.model, tensor(x), tensor(y), Noise::default(), n_total);
    f64::from(loss.into_data().try_to_vec::<f32>().unwrap()[0])
}

fn assert_close(got: f64, want: f64, what: &str) {
    let tolerance = 1e-5 * want.abs().max(1.0);
    assert!((got - want).abs() <= tolerance, "{what}: got {got}, want {want}");
}

/// Inputs 2, one hidden layer of 3 that passes the inputs through (the third unit is always 0 for
/// the non-negative inputs used here), then the head.
fn pass_through_trunk(learner: &mut NetLearner) {
    let mut trunk = learner.model.trunk.remove(0);
    set_dense(&mut trunk, &[1.0, 0.0, 0.0, 0.0, 1.0, 0.0], &[0.0, 0.0, 0.0], learner);
    learner.model.trunk.insert(0, trunk);
}

const TRUNK_WEIGHTS_SQUARED: f64 = 2.0;

/// Categorical over 3 classes. Head rows: input 0 gives logits (0, ln 2, ln 5), input 1 gives
/// (ln 3, 0, 0); the head bias adds 0.5 to every logit, which a softmax ignores.
fn categorical(l2: f32) -> NetLearner {
    let mut config = NetConfig::categorical(2, 3, vec![3]);
    config.dropout = DropoutConfig::None;
    config.training.l2 = l2;
    let mut learner = NetLearner::new(config, 0).unwrap();
    pass_through_trunk(&mut learner);
    let (l2_, l3, l5) = (2f32.ln(), 3f32.ln(), 5f32.ln());
    let mut head = learner.model.head.clone();
    set_dense(
        &mut head,
        &[0.0, l2_, l5, l3, 0.0, 0.0, 0.0, 0.0, 0.0],
        &[0.5, 0.5, 0.5],
        &learner,
    );
    learner.model.head = head;
    learner
}

const CATEGORICAL_X: [&[f32]; 3] = [&[1.0, 0.0], &[0.0, 1.0], &[1.0, 1.0]];
/// One-hot labels 1, 0, 2.
const CATEGORICAL_Y: [&[f32]; 3] = [&[0.0, 1.0, 0.0], &[1.0, 0.0, 0.0], &[0.0, 0.0, 1.0]];

#[test]
fn cross_entropy_is_the_sum_over_rows_of_minus_log_p_of_the_label() {
    // Row 0: softmax(0, ln 2, ln 5) = (1, 2, 5) / 8, label 1: -ln(2/8) = ln 4.
    // Row 1: softmax(ln 3, 0, 0) = (3, 1, 1) / 5, label 0: -ln(3/5).
    // Row 2: softmax(ln 3, ln 2, ln 5) = (3, 2, 5) / 10, label 2: -ln(5/10) = ln 2.
    // Summed over the rows, as the original (not averaged).
    let want = 4f64.ln() + (5.0f64 / 3.0).ln() + 2f64.ln();
    let learner = categorical(0.0);
    assert_close(
        loss_of(&learner, &CATEGORICAL_X, &CATEGORICAL_Y, 3),
        want,
        "cross-entropy",
    );
}

#[test]
fn l2_adds_half_of_l2_times_the_squared_weights_and_leaves_biases_out() {
    let l2 = 0.01;
    let head_squared = 2f64.ln().powi(2) + 5f64.ln().powi(2) + 3f64.ln().powi(2);
    let plain = loss_of(&categorical(0.0), &CATEGORICAL_X, &CATEGORICAL_Y, 3);
    let with_l2 = loss_of(&categorical(l2), &CATEGORICAL_X, &CATEGORICAL_Y, 3);
    // The original's `l2 * sum W^2 / 2`; the head's biases (3 x 0.5^2) would add 0.00375 more if
    // they were counted.
    assert_close(
        with_l2 - plain,
        f64::from(l2) * (TRUNK_WEIGHTS_SQUARED + head_squared) / 2.0,
        "L2 term",
    );
}

/// Gaussian over 3 action dims bounded by (2, 0.5, 1); means `max * tanh(out)`:
/// input 0 gives means (1, 0, -0.25), input 1 gives (0, 0.4, 0). The log-variance head gives
/// (ln 2, 0, 1) for input 0 and (-ln 4, 30, 0) for input 1, before the bound `log_var_min`.
fn gaussian_bounded(loss: GaussianLoss, dropout: DropoutConfig, l2: f32, log_var_min: Option<f32>) -> NetLearner {
    let mut config = NetConfig::gaussian(2, vec![2.0, 0.5, 1.0], vec![3]);
    config.head = HeadConfig::Gaussian {
        max_action: vec![2.0, 0.5, 1.0],
        loss,
        log_var_min,
    };
    config.dropout = dropout;
    config.training.l2 = l2;
    let mut learner = NetLearner::new(config, 0).unwrap();
    pass_through_trunk(&mut learner);
    let mean_out = [
        0.5f32.atanh(),
        0.0,
        (-0.25f32).atanh(),
        0.0,
        0.8f32.atanh(),
        0.0,
        0.0,
        0.0,
        0.0,
    ];
    let mut head = learner.model.head.clone();
    set_dense(&mut head, &mean_out, &[0.0; 3], &learner);
    learner.model.head = head;
    if let Some(mut log_var) = learner.model.log_var.clone() {
        let lv = [2f32.ln(), 0.0, 1.0, -(4f32.ln()), 30.0, 0.0, 0.0, 0.0, 0.0];
        set_dense(&mut log_var, &lv, &[0.0; 3], &learner);
        learner.model.log_var = Some(log_var);
    }
    learner
}

/// [`gaussian_bounded`] without a bound (the original's unbounded log-variance).
fn gaussian(loss: GaussianLoss, dropout: DropoutConfig, l2: f32) -> NetLearner {
    gaussian_bounded(loss, dropout, l2, None)
}

const GAUSSIAN_X: [&[f32]; 2] = [&[1.0, 0.0], &[0.0, 1.0]];
/// Squared errors against the means above: (0.25, 0.01, 0) and (1, 0, 1).
const GAUSSIAN_Y: [&[f32]; 2] = [&[0.5, 0.1, -0.25], &[1.0, 0.4, -1.0]];

#[test]
fn mse_averages_squared_errors_over_rows_and_action_dims() {
    let learner = gaussian(GaussianLoss::Mse, DropoutConfig::None, 0.0);
    assert!(
        learner.model.log_var.is_none(),
        "the MSE head has no log-variance output"
    );
    // The mean over all 2 x 3 elements, as the original.
    let want = (0.25 + 0.01 + 0.0 + 1.0 + 0.0 + 1.0) / 6.0;
    assert_close(loss_of(&learner, &GAUSSIAN_X, &GAUSSIAN_Y, 2), want, "MSE");
}

#[test]
fn heteroscedastic_loss_weighs_each_error_by_exp_minus_log_var_sums_dims_and_averages_rows() {
    let learner = gaussian(GaussianLoss::Heteroscedastic, DropoutConfig::None, 0.0);
    // Row 0: 0.25 e^{-ln 2} + ln 2,  0.01 e^0 + 0,  0 e^{-1} + 1.
    // Row 1: 1 e^{ln 4} - ln 4,      0 e^{-30} + 30,  1 e^0 + 0.
    let row0 = 0.125 + 2f64.ln() + 0.01 + 1.0;
    let row1 = 4.0 - 4f64.ln() + 30.0 + 1.0;
    let want = (row0 + row1) / 2.0;
    assert_close(loss_of(&learner, &GAUSSIAN_X, &GAUSSIAN_Y, 2), want, "heteroscedastic");
}

/// The bounded log-variance `m + sqrt((r - m)^2 + 1) - 1` of a raw output `r`.
fn bounded(raw: f64, min: f64) -> f64 {
    min + ((raw - min).powi(2) + 1.0).sqrt() - 1.0
}

#[test]
fn the_bounded_log_variance_enters_the_loss_in_place_of_the_raw_one() {
    let m = 1.0f32;
    let learner = gaussian_bounded(GaussianLoss::Heteroscedastic, DropoutConfig::None, 0.0, Some(m));
    let m = f64::from(m);
    let term = |err2: f64, raw: f64| {
        let lv = bounded(raw, m);
        err2 * (-lv).exp() + lv
    };
    let row0 = term(0.25, 2f64.ln()) + term(0.01, 0.0) + term(0.0, 1.0);
    let row1 = term(1.0, -(4f64.ln())) + term(0.0, 30.0) + term(1.0, 0.0);
    assert_close(
        loss_of(&learner, &GAUSSIAN_X, &GAUSSIAN_Y, 2),
        (row0 + row1) / 2.0,
        "heteroscedastic bounded below by 1",
    );
    // The bound's shape: exactly m at the raw value m, never below it, and on both sides
    // |r - m| + m - 1 far from it (so above m the raw value shifted by -1).
    assert!((bounded(m, m) - m).abs() < 1e-12);
    assert!(bounded(m + 1e-3, m) > m && bounded(m - 1e-3, m) > m);
    assert!((bounded(40.0, m) - 39.0).abs() < 0.02);
    assert!((bounded(m - 40.0, m) - (m + 39.0)).abs() < 0.02);
}

#[test]
fn l2_counts_the_log_variance_head_too() {
    let l2 = 1e-3;
    let plain = gaussian(GaussianLoss::Heteroscedastic, DropoutConfig::None, 0.0);
    let with_l2 = gaussian(GaussianLoss::Heteroscedastic, DropoutConfig::None, l2);
    let head = 0.5f64.atanh().powi(2) + 0.25f64.atanh().powi(2) + 0.8f64.atanh().powi(2);
    let log_var = 2f64.ln().powi(2) + 1.0 + 4f64.ln().powi(2) + 900.0;
    assert_close(
        loss_of(&with_l2, &GAUSSIAN_X, &GAUSSIAN_Y, 2) - loss_of(&plain, &GAUSSIAN_X, &GAUSSIAN_Y, 2),
        f64::from(l2) * (TRUNK_WEIGHTS_SQUARED + head + log_var) / 2.0,
        "L2 term with a log-variance head",
    );
}

/// The heteroscedastic Gaussian learner with concrete dropout (temperature 0.1) and a different
/// rate per layer: trunk 0.1 (as initialised), head 0.2, log-variance head 0.3.
pub(crate) fn concrete_with_three_rates(length_scale: f32) -> NetLearner {
    let dropout = DropoutConfig::Concrete {
        init_rate: 0.1,
        temperature: 0.1,
        length_scale,
        eps: crate::DEFAULT_CONCRETE_EPS,
    };
    let mut learner = gaussian(GaussianLoss::Heteroscedastic, dropout, 0.0);
    let logit = |p: f32| (p / (1.0 - p)).ln();
    learner.model.head.p_logit = Some(param(&[logit(0.2)], [1, 1], &learner));
    let mut log_var = learner.model.log_var.clone().unwrap();
    log_var.p_logit = Some(param(&[logit(0.3)], [1, 1], &learner));
    learner.model.log_var = Some(log_var);
    // The copy predictions use.
    learner.set_model(learner.model.clone());
    learner
}

#[test]
fn concrete_regulariser_sums_every_dense_layer_and_is_added_once_per_action_dim() {
    let (length_scale, n_total) = (0.5f32, 10usize);
    let plain = gaussian(GaussianLoss::Heteroscedastic, DropoutConfig::None, 0.0);
    let learner = concrete_with_three_rates(length_scale);

    // Gal, Hron & Kendall (2017): per layer, (l^2 / N) sum W^2 / (1 - p)
    // + (2 / N) K (p ln p + (1 - p) ln(1 - p)), K the layer's input width.
    let n = n_total as f64;
    let w_reg = f64::from(length_scale).powi(2) / n;
    let layer = |weights_squared: f64, p: f64, inputs: f64| {
        w_reg * weights_squared / (1.0 - p) + 2.0 / n * inputs * (p * p.ln() + (1.0 - p) * (1.0 - p).ln())
    };
    let head = 0.5f64.atanh().powi(2) + 0.25f64.atanh().powi(2) + 0.8f64.atanh().powi(2);
    let log_var = 2f64.ln().powi(2) + 1.0 + 4f64.ln().powi(2) + 900.0;
    let regulariser = layer(TRUNK_WEIGHTS_SQUARED, 0.1, 2.0) + layer(head, 0.2, 3.0) + layer(log_var, 0.3, 3.0);
    let data = loss_of(&plain, &GAUSSIAN_X, &GAUSSIAN_Y, n_total);
    // The original adds the regulariser inside its sum over the 3 action dims.
    assert_close(
        loss_of(&learner, &GAUSSIAN_X, &GAUSSIAN_Y, n_total),
        data + 3.0 * regulariser,
        "heteroscedastic loss plus the concrete regulariser",
    );
}

/// Two Adam steps (burn's defaults: beta 0.9 / 0.999, our epsilon 1e-8) on one state, for the net
/// `1 -> 1 hidden -> 1` with MSE, tanh mean bounded by 1 and every parameter a scalar, each
/// gradient clipped to `clip` in absolute value (a scalar's L2 norm) when given: the parameters
/// `[w1, b1, w2, b2]` after each step, in f64.
fn adam_reference(start: [f64; 4], x: f64, y: f64, lr: f64, clip: Option<f64>) -> [f64; 4] {
    let (beta1, beta2, eps) = (0.9f64, 0.999f64, 1e-8);
    let mut p = start;
    let (mut m, mut v) = ([0.0f64; 4], [0.0f64; 4]);
    for t in 1..=2 {
        let [w1, b1, w2, b2] = p;
        let pre = w1 * x + b1;
        assert!(pre > 0.0, "the reference assumes the ReLU stays on");
        let mean = (w2 * pre + b2).tanh();
        let g_out = -2.0 * (y - mean) * (1.0 - mean * mean);
        let grads = [g_out * w2 * x, g_out * w2, g_out * pre, g_out];
        for i in 0..4 {
            let g = match clip {
                Some(c) if grads[i].abs() > c => grads[i].signum() * c,
                _ => grads[i],
            };
            m[i] = beta1 * m[i] + (1.0 - beta1) * g;
            v[i] = beta2 * v[i] + (1.0 - beta2) * g * g;
            let m_hat = m[i] / (1.0 - beta1.powi(t));
            let v_hat = v[i] / (1.0 - beta2.powi(t));
            p[i] -= lr * m_hat / (v_hat.sqrt() + eps);
        }
    }
    p
}

#[test]
fn gradient_clipping_bounds_each_parameter_tensor_before_adam() {
    let (start, x, y, lr, clip) = ([0.5f32, 0.1, 0.8, 0.0], 1.0f32, 0.9f32, 0.3, 0.01f32);
    let mut config = NetConfig::gaussian(1, vec![1.0], vec![1]);
    config.head = HeadConfig::Gaussian {
        max_action: vec![1.0],
        loss: GaussianLoss::Mse,
        log_var_min: None,
    };
    config.dropout = DropoutConfig::None;
    config.training.l2 = 0.0;
    config.training.learning_rate = lr;
    config.training.epochs = 2;
    config.training.batch_size = 1;
    config.training.grad_clip_norm = Some(clip);
    let mut learner = NetLearner::new(config, 0).unwrap();
    let mut trunk = learner.model.trunk[0].clone();
    set_dense(&mut trunk, &[start[0]], &[start[1]], &learner);
    learner.model.trunk[0] = trunk;
    let mut head = learner.model.head.clone();
    set_dense(&mut head, &[start[2]], &[start[3]], &learner);
    learner.model.head = head;
    let mut data = LabelledSet::new();
    data.push(
        Observation::vector(vec![x]),
        Action::Continuous(vec![y]),
        Driver::Learner,
        0,
    );
    let stats = learner.train(&data, &mut SeededRng::seed_from_u64(0)).unwrap();
    assert_eq!(stats.steps, 2);

    let got = [
        values(&learner.model.trunk[0].weight)[0],
        values(&learner.model.trunk[0].bias)[0],
        values(&learner.model.head.weight)[0],
        values(&learner.model.head.bias)[0],
    ];
    let start64 = start.map(f64::from);
    let clipped = adam_reference(start64, x.into(), y.into(), lr, Some(clip.into()));
    let unclipped = adam_reference(start64, x.into(), y.into(), lr, None);
    for i in 0..4 {
        // burn divides by the norm plus 1e-6 when it clips; relative to a clip of 0.01 that is
        // 1e-4 of each gradient, which Adam's normalisation nearly cancels.
        let tolerance = 1e-4;
        assert!(
            (f64::from(got[i]) - clipped[i]).abs() < tolerance,
            "parameter {i}: got {}, the clipped reference {}",
            got[i],
            clipped[i]
        );
        // The check has power: without clipping the second step lands elsewhere.
        assert!(
            (unclipped[i] - clipped[i]).abs() > 10.0 * tolerance,
            "parameter {i}: clipping makes no difference here ({} vs {})",
            unclipped[i],
            clipped[i]
        );
    }
}

#[test]
fn categorical_logits_start_standard_normal_and_the_other_layers_glorot() {
    let learner = NetLearner::new(NetConfig::categorical(8, 4, vec![64, 64]), 3).unwrap();
    let std = |p: &Param<Tensor<2>>| {
        let v = values(p);
        let mean = v.iter().map(|&x| f64::from(x)).sum::<f64>() / v.len() as f64;
        (v.iter().map(|&x| (f64::from(x) - mean).powi(2)).sum::<f64>() / v.len() as f64).sqrt()
    };
    // The original's N(0, 1) logits kernel: 256 draws, their standard deviation near 1.
    let head = std(&learner.model.head.weight);
    assert!((0.85..1.15).contains(&head), "logits kernel std {head}");
    // Glorot-uniform 64 x 64: limit sqrt(6 / 128), std limit / sqrt(3) = 0.125.
    let hidden = std(&learner.model.trunk[1].weight);
    assert!((0.11..0.14).contains(&hidden), "hidden kernel std {hidden}");
    let gaussian = NetLearner::new(NetConfig::gaussian(8, vec![1.0; 4], vec![64]), 3).unwrap();
    let head = std(&gaussian.model.head.weight);
    // Glorot 64 x 4: limit sqrt(6 / 68) = 0.297, std 0.171.
    assert!((0.14..0.2).contains(&head), "Gaussian head kernel std {head}");
}
