//! Observations: flat f32 values with a shape, cheap to clone and to keep in a pool.

use std::sync::Arc;

use serde::{Deserialize, Serialize};

use crate::error::SpaceError;

/// How an observation's values are stored.
#[derive(Clone, Debug, PartialEq)]
enum Storage {
    /// Plain f32 values, shared.
    F32(Arc<[f32]>),
    /// A stack of u8 frames, each shared with the other observations that contain it (a pool
    /// of stacked Atari frames stores every frame once). Values read as `byte / 255`.
    Frames(Arc<[Arc<[u8]>]>),
}

/// One observation: a flat array of f32 values and its shape (row-major).
///
/// Cloning is cheap (the values are reference-counted), so the pool can keep the learner's and
/// the expert's view of every visited state without copying them.
#[derive(Clone, Debug, PartialEq)]
pub struct Observation {
    shape: Arc<[usize]>,
    storage: Storage,
}

impl Observation {
    /// An observation of the given shape from flat row-major values.
    pub fn new(values: Vec<f32>, shape: Vec<usize>) -> Result<Self, SpaceError> {
        let size: usize = shape.iter().product();
        if size != values.len() {
            return Err(SpaceError::Invalid(format!(
                "observation of shape {shape:?} needs {size} values, got {}",
                values.len()
            )));
        }
        Ok(Observation {
            shape: shape.into(),
            storage: Storage::F32(values.into()),
        })
    }

    /// A flat observation (shape `[values.len()]`).
    pub fn vector(values: Vec<f32>) -> Self {
        let n = values.len();
        Observation {
            shape: vec![n].into(),
            storage: Storage::F32(values.into()),
        }
    }

    /// A stack of `frames.len()` grayscale frames of `height x width` bytes, shape
    /// `[frames, height, width]`, read as `byte / 255`. The frames are shared, not copied.
    pub fn stacked_frames(frames: Vec<Arc<[u8]>>, height: usize, width: usize) -> Result<Self, SpaceError> {
        if let Some((i, f)) = frames.iter().enumerate().find(|(_, f)| f.len() != height * width) {
            return Err(SpaceError::Invalid(format!(
                "frame {i} has {} bytes, a {height}x{width} frame needs {}",
                f.len(),
                height * width
            )));
        }
        Ok(Observation {
            shape: vec![frames.len(), height, width].into(),
            storage: Storage::Frames(frames.into()),
        })
    }

    /// The shape, row-major.
    pub fn shape(&self) -> &[usize] {
        &self.shape
    }

    /// Number of values.
    pub fn len(&self) -> usize {
        self.shape.iter().product()
    }

    /// Whether the observation holds no values.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The values as a slice, when they are stored as f32 (not for stacked frames).
    pub fn as_slice(&self) -> Option<&[f32]> {
        match &self.storage {
            Storage::F32(v) => Some(v),
            Storage::Frames(_) => None,
        }
    }

    /// The shared frames, when this is a stack of u8 frames.
    pub fn frames(&self) -> Option<&[Arc<[u8]>]> {
        match &self.storage {
            Storage::F32(_) => None,
            Storage::Frames(f) => Some(f),
        }
    }

    /// Writes the values into `out`, which must hold exactly [`len`](Self::len) values.
    ///
    /// # Panics
    /// If `out` has the wrong length: that is a bug in the caller, not bad input.
    pub fn write_to(&self, out: &mut [f32]) {
        assert_eq!(out.len(), self.len(), "Observation::write_to: wrong output length");
        match &self.storage {
            Storage::F32(v) => out.copy_from_slice(v),
            Storage::Frames(frames) => {
                for (chunk, frame) in out.chunks_exact_mut(self.shape[1] * self.shape[2]).zip(frames.iter()) {
                    for (o, &b) in chunk.iter_mut().zip(frame.iter()) {
                        *o = f32::from(b) / 255.0;
                    }
                }
            }
        }
    }

    /// The values as a new vector.
    pub fn to_vec(&self) -> Vec<f32> {
        let mut out = vec![0.0; self.len()];
        self.write_to(&mut out);
        out
    }

    /// Calls `block(address, bytes)` for each heap block this observation points to: its shape,
    /// its values (or its list of frames and each frame), each with its reference counts. A
    /// block shared by several observations is reported by each; [`LabelledSet::heap_bytes`]
    /// counts it once.
    ///
    /// [`LabelledSet::heap_bytes`]: crate::LabelledSet::heap_bytes
    pub(crate) fn heap_blocks(&self, mut block: impl FnMut(usize, usize)) {
        const COUNTS: usize = 2 * std::mem::size_of::<usize>();
        block(
            self.shape.as_ptr() as usize,
            std::mem::size_of_val(&*self.shape) + COUNTS,
        );
        match &self.storage {
            Storage::F32(v) => block(v.as_ptr() as usize, std::mem::size_of_val(&**v) + COUNTS),
            Storage::Frames(frames) => {
                block(frames.as_ptr() as usize, std::mem::size_of_val(&**frames) + COUNTS);
                for f in frames.iter() {
                    block(f.as_ptr() as usize, f.len() + COUNTS);
                }
            }
        }
    }

    /// Fails with the index and value of the first value that is NaN or infinite.
    pub fn check_finite(&self) -> Result<(), SpaceError> {
        match &self.storage {
            Storage::F32(v) => match v.iter().position(|x| !x.is_finite()) {
                None => Ok(()),
                Some(i) => Err(SpaceError::NotFinite { index: i, value: v[i] }),
            },
            Storage::Frames(_) => Ok(()),
        }
    }
}

/// The serialised form: the shape and the values, materialised as f32.
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct ObservationRepr {
    shape: Vec<usize>,
    values: Vec<f32>,
}

impl Serialize for Observation {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        ObservationRepr {
            shape: self.shape.to_vec(),
            values: self.to_vec(),
        }
        .serialize(serializer)
    }
}

impl<'de> Deserialize<'de> for Observation {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        let repr = ObservationRepr::deserialize(deserializer)?;
        Observation::new(repr.values, repr.shape).map_err(serde::de::Error::custom)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shape_must_match_the_values() {
        assert!(Observation::new(vec![0.0; 6], vec![2, 3]).is_ok());
        let err = Observation::new(vec![0.0; 5], vec![2, 3]).unwrap_err().to_string();
        assert!(err.contains("[2, 3]") && err.contains('5'), "{err}");
    }

    #[test]
    fn nan_is_reported_with_its_index() {
        let obs = Observation::vector(vec![0.0, 1.0, f32::NAN]);
        let err = obs.check_finite().unwrap_err().to_string();
        assert!(err.contains("index 2") && err.contains("NaN"), "{err}");
    }

    #[test]
    fn stacked_frames_share_bytes_and_read_as_unit_floats() {
        let f1: Arc<[u8]> = vec![0u8, 255, 51, 102].into();
        let f2: Arc<[u8]> = vec![255u8; 4].into();
        let a = Observation::stacked_frames(vec![f1.clone(), f2.clone()], 2, 2).unwrap();
        let b = Observation::stacked_frames(vec![f2.clone(), f1.clone()], 2, 2).unwrap();
        assert_eq!(a.shape(), &[2, 2, 2]);
        assert_eq!(a.to_vec(), vec![0.0, 1.0, 0.2, 0.4, 1.0, 1.0, 1.0, 1.0]);
        // Both stacks point at the same two frames: nothing was copied.
        assert!(Arc::ptr_eq(&a.frames().unwrap()[0], &b.frames().unwrap()[1]));
        assert_eq!(Arc::strong_count(&f1), 3);
    }

    #[test]
    fn serde_round_trip_keeps_shape_and_values() {
        let obs = Observation::new(vec![1.5, -2.0, 0.25, 4.0], vec![2, 2]).unwrap();
        let json = serde_json::to_string(&obs).unwrap();
        let back: Observation = serde_json::from_str(&json).unwrap();
        assert_eq!(back, obs);
        assert!(serde_json::from_str::<Observation>(r#"{"shape":[3],"values":[1.0]}"#).is_err());
    }
}
