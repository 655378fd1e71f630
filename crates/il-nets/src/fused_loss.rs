//! The loss of the plain-buffer update (`fused.rs`) and the gradient it starts: the heads' data
//! terms (summed cross-entropy, MSE, the heteroscedastic loss), the concrete regulariser and L2,
//! as `NetLearner::loss` computes them through burn's graph.

use crate::config::{Backend, DropoutConfig, HeadConfig, NetParams, TrunkConfig};
use crate::fused::{Fused, sum_of_squares, sums_of_squares};

/// The loss settings, as `NetLearner::loss` reads them, of the learners that train on plain
/// buffers: every MLP on the flex backend. `None` for the convolution nets and for the ndarray
/// backend, which train through burn's graph.
pub(crate) fn loss_settings(params: &NetParams) -> Option<Loss> {
    let config = params.config();
    // A checked config names only a backend this build has.
    if !matches!(config.trunk, TrunkConfig::Mlp { .. }) || config.backend != Backend::Flex {
        return None;
    }
    let head = match &config.head {
        HeadConfig::Categorical { .. } => Head::Categorical,
        HeadConfig::Gaussian { max_action, .. } => Head::Gaussian {
            max_action: max_action.clone(),
            log_var: params.heteroscedastic().then(|| params.log_var_min()),
        },
    };
    let dropout = match config.dropout {
        DropoutConfig::Concrete {
            length_scale,
            temperature,
            ..
        } => Dropout::Concrete {
            length_scale,
            temperature,
        },
        DropoutConfig::Mc { .. } | DropoutConfig::None => Dropout::Fixed,
    };
    Some(Loss {
        head,
        dropout,
        l2: config.training.l2,
    })
}

/// The loss's settings, as `NetLearner::loss` reads them.
pub(crate) struct Loss {
    pub head: Head,
    pub dropout: Dropout,
    pub l2: f32,
}

/// The head's data term.
pub(crate) enum Head {
    /// Cross-entropy of the softmax, summed over the rows.
    Categorical,
    /// `max_action * tanh(out)` (`[dims]` bounds); heteroscedastic with the log-variance's least
    /// value if bounded (`Some(None)`: unbounded), else MSE averaged over every element.
    Gaussian {
        max_action: Vec<f32>,
        log_var: Option<Option<f32>>,
    },
}

/// Whether the layers learn their drop rates.
pub(crate) enum Dropout {
    /// Concrete dropout: every dense layer's rate, and the regulariser.
    Concrete { length_scale: f32, temperature: f32 },
    /// MC dropout's fixed masks, or none.
    Fixed,
}

impl Loss {
    /// Concrete dropout's temperature (1 for the fixed masks, which do not read it).
    pub(crate) fn temperature(&self) -> f32 {
        match self.dropout {
            Dropout::Concrete { temperature, .. } => temperature,
            Dropout::Fixed => 1.0,
        }
    }
}

impl Fused {
    /// The data term and the gradient of the heads' outputs.
    #[inline(always)]
    pub(crate) fn head_loss(&mut self, y: &[f32], rows: usize) -> f32 {
        let trunk = self.trunk;
        let r = rows as f32;
        let (head, rest) = self.layers.split_at_mut(trunk + 1);
        let head = &mut head[trunk];
        let dims = head.n;
        head.d_out.resize(rows * dims, 0.0);
        let mut total = 0.0f32;
        match (&self.loss.head, rest.first_mut()) {
            (Head::Categorical, _) => {
                // -sum y log softmax(out); its gradient softmax(out) sum(y) - y.
                for ((out, y), d) in head
                    .out
                    .chunks(dims)
                    .zip(y.chunks(dims))
                    .zip(head.d_out.chunks_mut(dims))
                {
                    let max = out.iter().fold(f32::NEG_INFINITY, |m, &v| m.max(v));
                    let log_sum = out.iter().map(|&v| (v - max).exp()).sum::<f32>().ln() + max;
                    let y_sum: f32 = y.iter().sum();
                    for ((&o, &t), d) in out.iter().zip(y).zip(d) {
                        let log_p = o - log_sum;
                        total -= t * log_p;
                        *d = log_p.exp() * y_sum - t;
                    }
                }
                total
            }
            (
                Head::Gaussian {
                    max_action,
                    log_var: Some(bound),
                },
                Some(lv_layer),
            ) => {
                lv_layer.d_out.resize(rows * dims, 0.0);
                for j in 0..rows * dims {
                    let max = max_action[j % dims];
                    let th = head.out[j].tanh();
                    let err = y[j] - max * th;
                    let raw = lv_layer.out[j];
                    let (lv, d_raw) = match *bound {
                        Some(m) => {
                            let u = raw - m;
                            let s = (u * u + 1.0).sqrt();
                            (s + (m - 1.0), u / s)
                        }
                        None => (raw, 1.0),
                    };
                    let e = (-lv).exp();
                    let err2 = err * err;
                    total += err2 * e + lv;
                    head.d_out[j] = (-2.0 * err * e / r) * max * (1.0 - th * th);
                    lv_layer.d_out[j] = ((1.0 - err2 * e) / r) * d_raw;
                }
                total / r
            }
            (Head::Gaussian { max_action, .. }, _) => {
                let count = r * dims as f32;
                for j in 0..rows * dims {
                    let max = max_action[j % dims];
                    let th = head.out[j].tanh();
                    let err = y[j] - max * th;
                    total += err * err;
                    head.d_out[j] = (-2.0 * err / count) * max * (1.0 - th * th);
                }
                total / count
            }
        }
    }

    /// The concrete regulariser (once per action dimension with the heteroscedastic loss, as the
    /// original) and L2; their gradients start the parameters' gradients.
    #[inline(always)]
    pub(crate) fn regularise(&mut self, n_total: usize) -> f32 {
        let l2 = self.loss.l2;
        let Dropout::Concrete { length_scale, .. } = self.loss.dropout else {
            let mut total = 0.0f32;
            for layer in &mut self.layers {
                if l2 > 0.0 {
                    total += l2 / 2.0 * sum_of_squares(&layer.w);
                    for (g, w) in layer.d_w.iter_mut().zip(&layer.w) {
                        *g = l2 * w;
                    }
                } else {
                    layer.d_w.fill(0.0);
                }
            }
            return total;
        };
        let n = n_total as f32;
        let copies = match self.loss.head {
            Head::Gaussian {
                ref max_action,
                log_var: Some(_),
            } => max_action.len() as f32,
            _ => 1.0,
        };
        let w_reg = length_scale * length_scale / n;
        let d_reg = 2.0 / n;
        let mut total = 0.0f32;
        let weights: Vec<&[f32]> = self.layers.iter().map(|l| &l.w[..]).collect();
        let all_squares = sums_of_squares(&weights);
        for (layer, squares) in self.layers.iter_mut().zip(all_squares) {
            let a = layer.a.expect("concrete dropout gives every dense layer a rate");
            let p = 1.0 / (1.0 + (-a).exp());
            let q = 1.0 / (1.0 + a.exp());
            let k = layer.k as f32;
            total += copies * (w_reg * squares / q + d_reg * k * (p * p.ln() + q * q.ln()));
            if l2 > 0.0 {
                total += l2 / 2.0 * squares;
            }
            // d/da (1 / q) = p / q; d/da (p ln p + q ln q) = p q (ln p - ln q) = p q a.
            layer.d_a = copies * (w_reg * squares * p / q + d_reg * k * p * q * a);
            let c = copies * 2.0 * w_reg / q + l2;
            for (g, w) in layer.d_w.iter_mut().zip(&layer.w) {
                *g = c * w;
            }
        }
        total
    }
}
