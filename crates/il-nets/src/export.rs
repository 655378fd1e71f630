//! The learner's weights as safetensors, with its `NetConfig` as JSON in the file's metadata, for
//! tools outside Rust (PyTorch, numpy); `python/rebuild_policy.py` rebuilds the net from them.

use std::collections::HashMap;

use burn::module::Param;
use burn::tensor::Tensor;
use safetensors::{Dtype, tensor::TensorView};

use crate::error::NetsError;
use crate::learner::NetLearner;

/// The metadata key holding the learner's `NetConfig` as JSON.
pub const CONFIG_KEY: &str = "net_config";

/// A parameter's shape and values.
fn param<const D: usize>(p: &Param<Tensor<D>>) -> (Vec<usize>, Vec<f32>) {
    let t = p.val();
    let shape = t.dims().to_vec();
    (shape, t.into_data().try_to_vec::<f32>().expect("f32 tensor"))
}

impl NetLearner {
    /// The weights as a safetensors file (f32, little-endian), named and laid out as:
    /// - `trunk.{i}.weight` `[in, out]` and `trunk.{i}.bias` `[out]` for each hidden dense layer
    ///   (`x W + b`, then ReLU; the transpose of PyTorch's `Linear.weight`);
    /// - `head.weight`, `head.bias` (logits, or the pre-`tanh` means scaled by `max_action`), and
    ///   `log_var.weight`, `log_var.bias` for a heteroscedastic head (the raw output, before the
    ///   bound `log_var_min`: `m + sqrt((r - m)^2 + 1) - 1`);
    /// - `convs.{i}.weight` `[out, in, k, k]` and `convs.{i}.bias` for the Nature-CNN trunk
    ///   (PyTorch's `Conv2d` layout; strides 4, 2, 1, no padding);
    /// - `{layer}.drop_rate` `[1]`, the learned concrete-dropout rate of a layer's input.
    ///
    /// The metadata's [`CONFIG_KEY`] holds the `NetConfig` as JSON.
    pub fn to_safetensors(&self) -> Result<Vec<u8>, NetsError> {
        let mut tensors: Vec<(String, (Vec<usize>, Vec<f32>))> = Vec::new();
        let net = self.valid_net();
        for (i, c) in net.convs.iter().enumerate() {
            tensors.push((format!("convs.{i}.weight"), param(&c.weight)));
            tensors.push((format!("convs.{i}.bias"), param(&c.bias)));
        }
        for (i, d) in net.dense().enumerate() {
            let name = net.dense_name(i);
            tensors.push((format!("{name}.weight"), param(&d.weight)));
            let (shape, bias) = param(&d.bias);
            tensors.push((format!("{name}.bias"), (vec![shape[1]], bias)));
            if let Some(rate) = d.rate() {
                tensors.push((format!("{name}.drop_rate"), (vec![1], vec![rate])));
            }
        }
        let bytes: Vec<(String, Vec<u8>, Vec<usize>)> = tensors
            .into_iter()
            .map(|(name, (shape, v))| (name, v.iter().flat_map(|x| x.to_le_bytes()).collect(), shape))
            .collect();
        let views = bytes
            .iter()
            .map(|(name, data, shape)| {
                TensorView::new(Dtype::F32, shape.clone(), data).map(|view| (name.clone(), view))
            })
            .collect::<Result<Vec<_>, _>>()
            .map_err(|e| NetsError::Export(e.to_string()))?;
        let config = serde_json::to_string(self.config()).map_err(|e| NetsError::Export(e.to_string()))?;
        let metadata = HashMap::from([(CONFIG_KEY.to_string(), config)]);
        safetensors::serialize(views, Some(metadata)).map_err(|e| NetsError::Export(e.to_string()))
    }
}
