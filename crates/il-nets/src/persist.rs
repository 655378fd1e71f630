//! Saving and loading a learner (config, seed, counters, weights and Adam state) in one file.

use std::path::{Path, PathBuf};

use burn::module::Module;
use burn::store::ModuleRecord;
use burn::tensor::Bytes;
use serde::{Deserialize, Serialize};

use crate::adam::Adam;
use crate::config::NetConfig;
use crate::error::NetsError;
use crate::learner::NetLearner;

/// First bytes of a saved learner.
const MAGIC: &[u8; 8] = b"QENETS02";

/// What is saved besides the tensors.
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct Header {
    config: NetConfig,
    seed: u64,
    act_calls: u64,
    eval_calls: u64,
    updates: u64,
}

fn section(out: &mut Vec<u8>, bytes: &[u8]) {
    out.extend_from_slice(&(bytes.len() as u64).to_le_bytes());
    out.extend_from_slice(bytes);
}

fn take<'a>(input: &mut &'a [u8], path: &Path, what: &str) -> Result<&'a [u8], NetsError> {
    let bad = |reason: String| NetsError::BadFile {
        path: path.to_path_buf(),
        reason,
    };
    if input.len() < 8 {
        return Err(bad(format!("the file ends before the {what} section")));
    }
    let (len, rest) = input.split_at(8);
    let len = u64::from_le_bytes(len.try_into().expect("8 bytes")) as usize;
    if rest.len() < len {
        return Err(bad(format!(
            "the {what} section needs {len} bytes, {} are left",
            rest.len()
        )));
    }
    let (body, rest) = rest.split_at(len);
    *input = rest;
    Ok(body)
}

impl NetLearner {
    /// Writes the learner to `path`: its config, seed and counters, the weights and the Adam
    /// state, so that a loaded learner predicts and trains on exactly as this one would.
    pub fn save(&self, path: impl AsRef<Path>) -> Result<(), NetsError> {
        let path = path.as_ref();
        let bytes = self.to_bytes()?;
        std::fs::write(path, bytes).map_err(|source| NetsError::Io {
            action: "write",
            path: path.to_path_buf(),
            source,
        })
    }

    /// The bytes [`save`](Self::save) writes, for callers that write files their own way
    /// (atomically, with fsync).
    pub fn to_bytes(&self) -> Result<Vec<u8>, NetsError> {
        let bad = |reason: String| NetsError::BadFile {
            path: PathBuf::from("<learner being encoded>"),
            reason,
        };
        let header = Header {
            config: self.config().clone(),
            seed: self.seed,
            act_calls: self.act_calls,
            eval_calls: self.eval_calls,
            updates: self.updates,
        };
        let header = serde_json::to_vec(&header).map_err(|e| bad(format!("cannot encode the header: {e}")))?;
        let model = self
            .model
            .clone()
            .into_record()
            .into_bytes()
            .map_err(|e| bad(format!("cannot encode the weights: {e:?}")))?;
        let optim = self
            .optim
            .to_pack()
            .map_err(|e| bad(format!("cannot encode the optimiser state: {e:?}")))?;
        let mut out = MAGIC.to_vec();
        section(&mut out, &header);
        section(&mut out, &model);
        section(&mut out, &optim);
        Ok(out)
    }

    /// Reads a learner written by [`save`](Self::save).
    pub fn load(path: impl AsRef<Path>) -> Result<Self, NetsError> {
        let path = path.as_ref();
        let bytes = std::fs::read(path).map_err(|source| NetsError::Io {
            action: "read",
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_bytes(&bytes, path)
    }

    /// Reads a learner from the bytes of [`to_bytes`](Self::to_bytes); `path` names where they
    /// came from in errors.
    pub fn from_bytes(bytes: &[u8], path: &Path) -> Result<Self, NetsError> {
        let bad = |reason: String| NetsError::BadFile {
            path: path.to_path_buf(),
            reason,
        };
        let mut input = bytes
            .strip_prefix(MAGIC.as_slice())
            .ok_or_else(|| bad("it does not start with the il-nets marker".into()))?;
        let header: Header =
            serde_json::from_slice(take(&mut input, path, "header")?).map_err(|e| bad(format!("bad header: {e}")))?;
        let model = take(&mut input, path, "weights")?.to_vec();
        let optim = take(&mut input, path, "optimiser")?.to_vec();
        let mut learner = NetLearner::new(header.config, header.seed)?;
        let record =
            ModuleRecord::from_bytes(Bytes::from_bytes_vec(model)).map_err(|e| bad(format!("bad weights: {e:?}")))?;
        let net = learner
            .model
            .clone()
            .try_load_record(record)
            .map_err(|e| bad(format!("the weights do not fit the config: {e:?}")))?;
        learner.set_model(net);
        learner.optim = Adam::from_pack(learner.config().training.grad_clip_norm, Bytes::from_bytes_vec(optim))
            .map_err(|e| bad(format!("bad optimiser state: {e}")))?;
        learner
            .optim
            .check_fits(&learner.model)
            .map_err(|e| bad(format!("the optimiser state does not fit the config: {e}")))?;
        learner.act_calls = header.act_calls;
        learner.eval_calls = header.eval_calls;
        learner.updates = header.updates;
        Ok(learner)
    }
}
