//! What a finished run leaves for tools outside Rust: the policy's weights as safetensors (with
//! its `NetConfig` in the metadata and beside it as `policy.json`), and the labelled set as
//! numpy's `.npz` (`obs`, `actions`, `iteration`, `driver`).

use std::io::Write as _;
use std::path::Path;

use anyhow::Context;
use il_core::{Action, Driver, LabelledSet};
use il_nets::NetLearner;

use crate::files::write_atomically;

/// File names in a run folder.
pub const POLICY_FILE: &str = "policy.safetensors";
/// The learner's `NetConfig`, as JSON.
pub const POLICY_CONFIG_FILE: &str = "policy.json";
/// The labelled set.
pub const LABELS_FILE: &str = "labels.npz";

/// One `.npy` file (format 1.0) of a little-endian array of `descr` (`<f4`, `<i8`, `|u1`).
fn npy(descr: &str, shape: &[usize], data: &[u8]) -> Vec<u8> {
    let dims: Vec<String> = shape.iter().map(|d| d.to_string()).collect();
    let shape = match dims.len() {
        1 => format!("({},)", dims[0]),
        _ => format!("({})", dims.join(", ")),
    };
    let mut header = format!("{{'descr': '{descr}', 'fortran_order': False, 'shape': {shape}, }}");
    // Magic (6) + version (2) + length (2) + header + newline, padded to a multiple of 64.
    let unpadded = 10 + header.len() + 1;
    header.push_str(&" ".repeat(unpadded.next_multiple_of(64) - unpadded));
    header.push('\n');
    let mut out = Vec::with_capacity(10 + header.len() + data.len());
    out.extend_from_slice(b"\x93NUMPY\x01\x00");
    out.extend_from_slice(&(header.len() as u16).to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    out.extend_from_slice(data);
    out
}

/// The labelled set as the bytes of an `.npz` (a stored zip of `.npy` files): `obs` `[n, ...]`
/// float32 in the observations' shape, `actions` `[n]` int64 (discrete) or `[n, d]` float32,
/// `iteration` `[n]` int64 (the loop iteration that labelled it), `driver` `[n]` uint8 (0: the
/// expert drove to the state, 1: the learner did).
pub fn labels_npz(set: &LabelledSet) -> anyhow::Result<Vec<u8>> {
    let n = set.len();
    let obs_shape = set.observations().first().map_or(vec![0], |o| o.shape().to_vec());
    let mut obs = Vec::new();
    for (i, o) in set.observations().iter().enumerate() {
        anyhow::ensure!(
            o.shape() == obs_shape.as_slice(),
            "label {i}: observation shape {:?}, the first is {obs_shape:?}",
            o.shape()
        );
        let mut row = vec![0.0f32; o.len()];
        o.write_to(&mut row);
        obs.extend(row.iter().flat_map(|x| x.to_le_bytes()));
    }
    let (actions, action_shape, action_descr) = match set.actions().first() {
        Some(Action::Continuous(v)) => {
            let d = v.len();
            let mut bytes = Vec::with_capacity(n * d * 4);
            for (i, a) in set.actions().iter().enumerate() {
                match a {
                    Action::Continuous(v) if v.len() == d => bytes.extend(v.iter().flat_map(|x| x.to_le_bytes())),
                    other => anyhow::bail!("label {i}: action {other:?}, the first has {d} continuous values"),
                }
            }
            (bytes, vec![n, d], "<f4")
        }
        _ => {
            let mut bytes = Vec::with_capacity(n * 8);
            for (i, a) in set.actions().iter().enumerate() {
                match a {
                    Action::Discrete(k) => bytes.extend((*k as i64).to_le_bytes()),
                    other => anyhow::bail!("label {i}: action {other:?}, the first is discrete"),
                }
            }
            (bytes, vec![n], "<i8")
        }
    };
    let iterations: Vec<u8> = set
        .iterations()
        .iter()
        .flat_map(|&i| (i as i64).to_le_bytes())
        .collect();
    let drivers: Vec<u8> = set
        .drivers()
        .iter()
        .map(|d| match d {
            Driver::Expert => 0u8,
            Driver::Learner => 1u8,
        })
        .collect();
    let mut shape = vec![n];
    shape.extend(&obs_shape);
    let files = [
        ("obs.npy", npy("<f4", &shape, &obs)),
        ("actions.npy", npy(action_descr, &action_shape, &actions)),
        ("iteration.npy", npy("<i8", &[n], &iterations)),
        ("driver.npy", npy("|u1", &[n], &drivers)),
    ];
    let mut zip = zip::ZipWriter::new(std::io::Cursor::new(Vec::new()));
    let options = zip::write::SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Stored)
        .large_file(obs.len() > u32::MAX as usize / 2);
    for (name, bytes) in files {
        zip.start_file(name, options)?;
        zip.write_all(&bytes)?;
    }
    Ok(zip.finish()?.into_inner())
}

/// Writes the policy and the labelled set into `dir`, each file atomically.
pub fn write_exports(dir: &Path, learner: &NetLearner, labelled: &LabelledSet) -> anyhow::Result<()> {
    let weights = learner
        .to_safetensors()
        .with_context(|| format!("{}", dir.join(POLICY_FILE).display()))?;
    write_atomically(&dir.join(POLICY_FILE), &weights)?;
    let config = serde_json::to_string_pretty(learner.config())? + "\n";
    write_atomically(&dir.join(POLICY_CONFIG_FILE), config.as_bytes())?;
    write_atomically(&dir.join(LABELS_FILE), &labels_npz(labelled)?)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use std::io::Read as _;

    use il_core::Observation;

    use super::*;

    #[test]
    fn npy_headers_are_numpy_format_1_0_padded_to_64_bytes() {
        let f = npy("<f4", &[2, 3], &[0u8; 24]);
        assert_eq!(&f[..8], b"\x93NUMPY\x01\x00");
        let len = u16::from_le_bytes([f[8], f[9]]) as usize;
        assert_eq!((10 + len) % 64, 0);
        let header = std::str::from_utf8(&f[10..10 + len]).unwrap();
        assert!(
            header.starts_with("{'descr': '<f4', 'fortran_order': False, 'shape': (2, 3), }"),
            "{header}"
        );
        assert!(header.ends_with('\n'));
        assert_eq!(f.len(), 10 + len + 24);
        let one = npy("<i8", &[5], &[0u8; 40]);
        assert!(std::str::from_utf8(&one[10..]).unwrap().contains("'shape': (5,)"));
    }

    #[test]
    fn the_npz_holds_one_array_per_field_with_the_sets_values() {
        let mut set = LabelledSet::new();
        set.push(
            Observation::vector(vec![1.0, 2.0]),
            Action::Discrete(3),
            Driver::Expert,
            1,
        );
        set.push(
            Observation::vector(vec![-1.0, 0.5]),
            Action::Discrete(0),
            Driver::Learner,
            2,
        );
        let bytes = labels_npz(&set).unwrap();
        let mut zip = zip::ZipArchive::new(std::io::Cursor::new(bytes)).unwrap();
        let mut names: Vec<String> = zip.file_names().map(|n| n.unwrap().to_string()).collect();
        names.sort();
        assert_eq!(names, ["actions.npy", "driver.npy", "iteration.npy", "obs.npy"]);
        let mut read = |name: &str| {
            let mut f = zip.by_name(name).unwrap();
            let mut v = Vec::new();
            f.read_to_end(&mut v).unwrap();
            let len = u16::from_le_bytes([v[8], v[9]]) as usize;
            (
                String::from_utf8(v[10..10 + len].to_vec()).unwrap(),
                v[10 + len..].to_vec(),
            )
        };
        let (header, obs) = read("obs.npy");
        assert!(header.contains("'shape': (2, 2)"), "{header}");
        let obs: Vec<f32> = obs
            .chunks_exact(4)
            .map(|b| f32::from_le_bytes(b.try_into().unwrap()))
            .collect();
        assert_eq!(obs, [1.0, 2.0, -1.0, 0.5]);
        let (header, actions) = read("actions.npy");
        assert!(header.contains("'<i8'") && header.contains("(2,)"), "{header}");
        assert_eq!(actions, [3i64.to_le_bytes(), 0i64.to_le_bytes()].concat());
        assert_eq!(read("driver.npy").1, [0, 1]);
        assert_eq!(
            read("iteration.npy").1,
            [1i64.to_le_bytes(), 2i64.to_le_bytes()].concat()
        );
    }
}
