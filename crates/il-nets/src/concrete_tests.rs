//! Concrete dropout's relaxed masks: their values and slopes against the formula in f64, the
//! training forward pass against the same pass written as burn's sigmoid graph, and predictions
//! against training from the same draws.

use burn::tensor::activation::{relu, sigmoid};
use burn::tensor::{Tensor, TensorData};
use il_core::SeededRng;
use rand::SeedableRng;

use crate::learner::to_vec;
use crate::loss_tests::concrete_with_three_rates;
use crate::net::{Dense, Noise, Site};
use crate::noise::ConcreteRate;

/// `m(a) = (1 + e^a) / (1 + e^((log(p + eps) - log(1 - p + eps) + z) / t))`, `p = sigmoid(a)`, in f64.
fn mask_f64(a: f64, z: f64, t: f64, eps: f64) -> f64 {
    let (p, q) = (1.0 / (1.0 + (-a).exp()), 1.0 / (1.0 + a.exp()));
    (1.0 + a.exp()) / (1.0 + (((p + eps).ln() - (q + eps).ln() + z) / t).exp())
}

#[test]
fn the_relaxed_mask_and_its_slope_are_the_formulas_value_and_derivative() {
    // Rates from 0.5 down to 1e-9 at temperature 0.1, with the original's eps and without, and
    // draws that put `d` anywhere from -250 to 250 (f32's exp overflows past 88 and leaves the
    // normal range below -87).
    let t = 0.1f32;
    for eps in [1e-7f32, 0.0] {
        for p in [0.5f32, 0.1, 1e-3, 1e-5, 1e-7, 1e-9] {
            let a = (p / (1.0 - p)).ln();
            let rate = ConcreteRate::from_logit(a, t, eps);
            let (a64, t64, eps64) = (f64::from(a), f64::from(t), f64::from(eps));
            let (p64, q64) = (1.0 / (1.0 + (-a64).exp()), 1.0 / (1.0 + a64.exp()));
            let b = (p64 + eps64).ln() - (q64 + eps64).ln();
            let scale = 1.0 / q64;
            for i in 0..=2000 {
                let z = (-25.0 + f64::from(i) * 0.025 - b) as f32;
                let z64 = f64::from(z);
                let d = (b + z64) / t64;
                let what = format!("eps {eps}, p {p}, d {d}");
                // f32 rounds `b + z` to about 1e-7 of its terms, and `d` is that over `t`.
                let size = ((b.abs() + z64.abs()) / t64).max(1.0);
                let (m, slope) = rate.mask_and_slope(z);
                assert!(m.is_finite() && slope.is_finite(), "{what}: mask {m}, slope {slope}");
                assert_eq!(m.to_bits(), rate.mask(z).to_bits(), "{what}: predictions' mask");
                let want = mask_f64(a64, z64, t64, eps64);
                let tolerance = 1e-6 * size * want + 1e-35;
                assert!(
                    (f64::from(m) - want).abs() <= tolerance,
                    "{what}: mask {m}, want {want}"
                );
                // The quotient rule in f64: `m = (1 + e^a) / (1 + e^d)`, `d' = b' / t`.
                let db = p64 * q64 * (1.0 / (p64 + eps64) + 1.0 / (q64 + eps64));
                let want_slope =
                    a64.exp() / (1.0 + d.exp()) - (1.0 + a64.exp()) * d.exp() * db / t64 / (1.0 + d.exp()).powi(2);
                let drop = 1.0 / (1.0 + (-d).exp());
                // The slope's two terms set the scale of its error.
                let terms = want * (p64 + drop * db / t64);
                let tolerance = 1e-5 * size * terms + 1e-35;
                assert!(
                    (f64::from(slope) - want_slope).abs() <= tolerance,
                    "{what}: slope {slope}, want {want_slope}"
                );
            }
            // Sure to drop: nothing passes and the rate gets no gradient. Sure to keep: the
            // scale 1 / (1 - p), whose slope is p / (1 - p).
            let z = |d: f64| (d * t64 - b) as f32;
            assert_eq!(rate.mask_and_slope(z(250.0)), (0.0, 0.0));
            let (m, slope) = rate.mask_and_slope(z(-250.0));
            assert!((f64::from(m) - scale).abs() <= 1e-6 * scale, "p {p}: kept mask {m}");
            assert!((f64::from(slope) - p64 * scale).abs() <= 1e-6 * p64 * scale);
        }
    }
}

#[test]
fn below_eps_the_masks_stop_following_the_rate() {
    // With the original's eps 1e-7 a rate of 1e-9 draws the masks of about 1e-7, and so does
    // 1e-10; without eps each rate draws its own.
    let t = 0.1f32;
    let logit = |p: f32| (p / (1.0 - p)).ln();
    let masks = |p: f32, eps: f32| {
        let rate = ConcreteRate::from_logit(logit(p), t, eps);
        // Draws at which a rate near 1e-7 drops about half the time.
        [14.0f32, 16.0, 18.0].map(|z| rate.mask(z))
    };
    let (small, smaller) = (masks(1e-9, 1e-7), masks(1e-10, 1e-7));
    for (a, b) in small.iter().zip(&smaller) {
        assert!((a - b).abs() < 0.1, "eps 1e-7: {small:?} against {smaller:?}");
    }
    assert!(small[1] > 0.05 && small[1] < 0.95, "{small:?}");
    assert!(masks(1e-9, 0.0)[1] > 0.999 && masks(1e-10, 0.0)[1] > 0.999);
}

/// The dense forward pass of `learner`'s net with the logistic draws of `noise`, written as the
/// original's graph: `x * sigmoid(-(z + b) / t) * (1 / sigmoid(-a))` with `b = log(sigmoid(a) +
/// eps) - log(sigmoid(-a) + eps)`, then `x W + b` (and relu in the trunk).
fn sigmoid_graph(net: &crate::net::Net, x: Tensor<2>, noise: &Noise) -> (Tensor<2>, Tensor<2>) {
    let layer = |d: &Dense, x: Tensor<2>, i: usize| {
        let Some(Site::Concrete { z, rows, eps }) = &noise.sites[i] else {
            panic!("site {i} is not concrete")
        };
        let z = Tensor::<2>::from_data(TensorData::new(z.clone(), [*rows, z.len() / rows]), &x.device());
        let a = d.p_logit.as_ref().unwrap().val();
        let b = (sigmoid(a.clone()).add_scalar(*eps)).log() - (sigmoid(a.clone().neg()).add_scalar(*eps)).log();
        let keep = sigmoid((z + b).mul_scalar(-1.0 / noise.temperature));
        let scale = sigmoid(a.neg()).recip();
        (x * keep * scale).matmul(d.weight.val()) + d.bias.val()
    };
    let mut h = x;
    for (i, d) in net.trunk.iter().enumerate() {
        h = relu(layer(d, h, i));
    }
    let n = net.trunk.len();
    (
        layer(&net.head, h.clone(), n),
        layer(net.log_var.as_ref().unwrap(), h, n + 1),
    )
}

#[test]
fn training_gives_the_sigmoid_graphs_outputs_and_gradients() {
    // The masks are computed outside burn's graph and carry the rate's gradient through their
    // slopes; every output and every rate's and weight's gradient must be those of the graph.
    let learner = concrete_with_three_rates(0.5);
    let rows = 16;
    let noise = learner.sample_noise(rows, &mut SeededRng::seed_from_u64(9), true);
    let inputs: Vec<f32> = (0..rows * 2).map(|i| 0.1 + (i % 7) as f32 * 0.3).collect();
    let x = Tensor::<2>::from_data(TensorData::new(inputs, [rows, 2]), &learner.device);
    let weights = |k: usize| {
        let w: Vec<f32> = (0..rows * 3).map(|i| ((i * k) % 5) as f32 - 1.5).collect();
        Tensor::<2>::from_data(TensorData::new(w, [rows, 3]), &learner.device)
    };
    let net = &learner.model;
    let fused = net.forward_dense(x.clone(), noise.clone(), None);
    let (fused_out, fused_log_var) = (fused.out, fused.log_var.unwrap());
    let (graph_out, graph_log_var) = sigmoid_graph(net, x, &noise);
    let objective = |out: Tensor<2>, log_var: Tensor<2>| (out * weights(1)).sum() + (log_var * weights(2)).sum();
    let close = |got: &[f32], want: &[f32], what: &str| {
        assert_eq!(got.len(), want.len());
        let scale = want.iter().fold(1e-3f32, |m, w| m.max(w.abs()));
        for (i, (g, w)) in got.iter().zip(want).enumerate() {
            assert!((g - w).abs() <= 1e-5 * scale, "{what}[{i}]: {g}, the graph's {w}");
        }
    };
    close(&to_vec(fused_out.clone()), &to_vec(graph_out.clone()), "out");
    close(
        &to_vec(fused_log_var.clone()),
        &to_vec(graph_log_var.clone()),
        "log_var",
    );
    let fused_grads = objective(fused_out, fused_log_var).backward();
    let graph_grads = objective(graph_out, graph_log_var).backward();
    let layers = net.trunk.iter().chain([&net.head, net.log_var.as_ref().unwrap()]);
    for (i, d) in layers.enumerate() {
        let a = d.p_logit.as_ref().unwrap().val();
        let (got, want) = (a.grad(&fused_grads).unwrap(), a.grad(&graph_grads).unwrap());
        let (got, want) = (to_vec(got), to_vec(want));
        assert!(want[0].abs() > 1e-3, "layer {i}: the rate's gradient is not trivial");
        close(&got, &want, &format!("layer {i} rate logit gradient"));
        let w = d.weight.val();
        let (got, want) = (w.grad(&fused_grads).unwrap(), w.grad(&graph_grads).unwrap());
        close(&to_vec(got), &to_vec(want), &format!("layer {i} weight gradient"));
    }
}

#[test]
fn predictions_draw_the_relaxed_masks_training_would_from_the_same_uniforms() {
    // Training turns the logistic draws into masks with the layer's rate at that step,
    // predictions draw the masks themselves: from one stream they are the same numbers.
    let learner = concrete_with_three_rates(0.5);
    let rows = 64;
    let inputs: Vec<f32> = (0..rows * 2).map(|i| (i % 7) as f32 * 0.2).collect();
    let x = Tensor::<2>::from_data(TensorData::new(inputs, [rows, 2]), &learner.valid_device);
    let training = learner.sample_noise(rows, &mut SeededRng::seed_from_u64(5), true);
    let predicting = learner.sample_noise(rows, &mut SeededRng::seed_from_u64(5), false);
    let net = learner.valid_net();
    let outputs = |noise: &Noise| {
        let out = net.forward_dense(x.clone(), noise.clone(), None);
        let mut v = to_vec(out.out);
        v.extend(to_vec(out.log_var.unwrap()));
        v
    };
    let (want, got) = (outputs(&training), outputs(&predicting));
    assert_ne!(want, outputs(&Noise::default()), "the draws drop something");
    let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&want), bits(&got));
}
