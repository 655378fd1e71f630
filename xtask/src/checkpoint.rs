//! The binary format of a run's checkpoint: loop counters and labelled set in one file, next to
//! the learner file it names, so a killed run resumes exactly where it was saved.
//!
//! Layout of `checkpoint.bin`: the marker line (which carries the format version), then a
//! length-prefixed JSON header ([`Header`]), then one record per label: iteration (u32), driver
//! (u8), action (tag u8 then a u32 or a u32 count of f32s), observation (u32 rank, u32 dims, tag
//! u8, then f32 values or u8 frames), and last the CRC-32 of everything before it. Little-endian
//! throughout. A file of another version, cut short, or whose checksum does not match is an
//! error naming the file, never a labelled set read from garbage.

use std::path::Path;

use anyhow::{Context, bail};
use il_core::{Action, Driver, LabelledSet, LoopState, Observation};
use serde::{Deserialize, Serialize};

const MAGIC: &[u8] = b"qe-dagger checkpoint v2\n";
/// The marker of every version: `qe-dagger checkpoint v<N>\n`.
const MAGIC_PREFIX: &[u8] = b"qe-dagger checkpoint v";

/// What the checkpoint says besides the labels.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Header {
    /// The run config (JSON) the run was started with; a resume with another config is refused.
    pub config: String,
    /// The loop's counters after the last saved iteration.
    pub state: LoopState,
    /// File name of the learner saved with this checkpoint (in the same folder).
    pub learner_file: String,
    /// Number of labels that follow.
    pub labels: usize,
}

/// Encodes the checkpoint.
pub fn encode(header: &Header, labelled: &LabelledSet) -> Vec<u8> {
    let mut out = MAGIC.to_vec();
    let json = serde_json::to_vec(header).unwrap_or_else(|e| unreachable!("checkpoint header: {e}"));
    out.extend((json.len() as u64).to_le_bytes());
    out.extend(json);
    let u32_of = |n: usize| u32::try_from(n).unwrap_or_else(|_| unreachable!("checkpoint field over u32: {n}"));
    for (((obs, action), driver), iteration) in labelled
        .observations()
        .iter()
        .zip(labelled.actions())
        .zip(labelled.drivers())
        .zip(labelled.iterations())
    {
        out.extend(u32_of(*iteration).to_le_bytes());
        out.push(match driver {
            Driver::Expert => 0,
            Driver::Learner => 1,
        });
        match action {
            Action::Discrete(a) => {
                out.push(0);
                out.extend(u32_of(*a).to_le_bytes());
            }
            Action::Continuous(v) => {
                out.push(1);
                out.extend(u32_of(v.len()).to_le_bytes());
                v.iter().for_each(|x| out.extend(x.to_le_bytes()));
            }
        }
        out.extend(u32_of(obs.shape().len()).to_le_bytes());
        obs.shape().iter().for_each(|&d| out.extend(u32_of(d).to_le_bytes()));
        match (obs.as_slice(), obs.frames()) {
            (Some(values), _) => {
                out.push(0);
                values.iter().for_each(|x| out.extend(x.to_le_bytes()));
            }
            (None, Some(frames)) => {
                out.push(1);
                frames.iter().for_each(|f| out.extend_from_slice(f));
            }
            (None, None) => unreachable!("an observation is f32 values or u8 frames"),
        }
    }
    let crc = crc32fast::hash(&out);
    out.extend(crc.to_le_bytes());
    out
}

struct Reader<'a> {
    bytes: &'a [u8],
    path: &'a Path,
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize) -> anyhow::Result<&'a [u8]> {
        if self.bytes.len() < n {
            bail!("{}: the checkpoint is cut short", self.path.display());
        }
        let (head, rest) = self.bytes.split_at(n);
        self.bytes = rest;
        Ok(head)
    }
    fn u8(&mut self) -> anyhow::Result<u8> {
        Ok(self.take(1)?[0])
    }
    fn u32(&mut self) -> anyhow::Result<usize> {
        Ok(u32::from_le_bytes(self.take(4)?.try_into()?) as usize)
    }
    fn f32s(&mut self, n: usize) -> anyhow::Result<Vec<f32>> {
        let raw = self.take(n.checked_mul(4).context("checkpoint size overflow")?)?;
        Ok(raw
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect())
    }
}

/// Decodes a checkpoint written by [`encode`].
pub fn decode(path: &Path, bytes: &[u8]) -> anyhow::Result<(Header, LabelledSet)> {
    let bad = |what: &str| anyhow::anyhow!("{}: not a valid checkpoint ({what})", path.display());
    let Some(rest) = bytes.strip_prefix(MAGIC) else {
        return Err(match bytes.strip_prefix(MAGIC_PREFIX) {
            Some(v) => bad(&format!(
                "format v{}, this build reads v2",
                String::from_utf8_lossy(v.split(|&b| b == b'\n').next().unwrap_or_default())
            )),
            None => bad("no marker"),
        });
    };
    if rest.len() < 4 {
        bail!("{}: the checkpoint is cut short", path.display());
    }
    let (body, crc) = bytes.split_at(bytes.len() - 4);
    if crc32fast::hash(body).to_le_bytes() != crc {
        return Err(bad("its checksum does not match: the file is corrupt or cut short"));
    }
    let mut r = Reader {
        bytes: &rest[..rest.len() - 4],
        path,
    };
    let len = u64::from_le_bytes(r.take(8)?.try_into()?) as usize;
    let header: Header = serde_json::from_slice(r.take(len)?).map_err(|_| bad("bad header"))?;
    let mut labelled = LabelledSet::new();
    for _ in 0..header.labels {
        let iteration = r.u32()?;
        let driver = match r.u8()? {
            0 => Driver::Expert,
            1 => Driver::Learner,
            _ => return Err(bad("bad driver")),
        };
        let action = match r.u8()? {
            0 => Action::Discrete(r.u32()?),
            1 => {
                let n = r.u32()?;
                Action::Continuous(r.f32s(n)?)
            }
            _ => return Err(bad("bad action")),
        };
        let rank = r.u32()?;
        let shape = (0..rank).map(|_| r.u32()).collect::<anyhow::Result<Vec<_>>>()?;
        let size = shape
            .iter()
            .try_fold(1usize, |a, &d| a.checked_mul(d))
            .ok_or_else(|| bad("observation shape overflows"))?;
        let obs = match r.u8()? {
            0 => Observation::new(r.f32s(size)?, shape).map_err(|_| bad("bad observation"))?,
            1 if rank == 3 => {
                let frame = shape[1]
                    .checked_mul(shape[2])
                    .ok_or_else(|| bad("frame size overflows"))?;
                let frames = (0..shape[0])
                    .map(|_| r.take(frame).map(std::sync::Arc::from))
                    .collect::<anyhow::Result<Vec<_>>>()?;
                Observation::stacked_frames(frames, shape[1], shape[2]).map_err(|_| bad("bad frames"))?
            }
            _ => return Err(bad("bad observation storage")),
        };
        labelled.push(obs, action, driver, iteration);
    }
    if !r.bytes.is_empty() {
        return Err(bad("trailing bytes"));
    }
    Ok((header, labelled))
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;

    use super::*;

    #[test]
    fn a_checkpoint_round_trips_every_kind_of_label() {
        let mut set = LabelledSet::new();
        set.push(
            Observation::vector(vec![0.5, -1.25]),
            Action::Discrete(3),
            Driver::Expert,
            1,
        );
        set.push(
            Observation::vector(vec![1e-7, f32::MAX]),
            Action::Continuous(vec![0.1, -0.9]),
            Driver::Learner,
            2,
        );
        let frame: Arc<[u8]> = (0..6u8).collect::<Vec<_>>().into();
        set.push(
            Observation::stacked_frames(vec![frame.clone(), frame], 2, 3).unwrap(),
            Action::Discrete(0),
            Driver::Learner,
            7,
        );
        let header = Header {
            config: "{}".into(),
            state: LoopState {
                iteration: 7,
                total_queries: 3,
                elapsed_seconds: 1.5,
            },
            learner_file: "learner-7.bin".into(),
            labels: set.len(),
        };
        let bytes = encode(&header, &set);
        let (h, back) = decode(Path::new("c.bin"), &bytes).unwrap();
        assert_eq!(h, header);
        assert_eq!(back.observations(), set.observations());
        assert_eq!(back.actions(), set.actions());
        assert_eq!(back.drivers(), set.drivers());
        assert_eq!(back.iterations(), set.iterations());

        let e = decode(Path::new("c.bin"), &bytes[..bytes.len() - 3])
            .unwrap_err()
            .to_string();
        assert!(e.contains("c.bin") && e.contains("checksum"), "{e}");
        for at in [MAGIC.len() + 3, bytes.len() / 2, bytes.len() - 1] {
            let mut flipped = bytes.clone();
            flipped[at] ^= 0x10;
            let e = decode(Path::new("c.bin"), &flipped).unwrap_err().to_string();
            assert!(e.contains("c.bin") && e.contains("checksum"), "byte {at}: {e}");
        }
        let mut old = bytes.clone();
        old[MAGIC.len() - 2] = b'1';
        let e = decode(Path::new("c.bin"), &old).unwrap_err().to_string();
        assert!(e.contains("format v1, this build reads v2"), "{e}");
    }
}
