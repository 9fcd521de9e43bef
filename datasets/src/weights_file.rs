//! Skinning weights as files: float32 `.npy` arrays `[V, J]` in the vertex order of a capture's
//! `template/mesh.obj` and the joint order of its skeleton (the generator's true weights,
//! `train --initial-weights`, `eval --weights`), and their carrying onto another mesh.

use std::path::Path;

use glam::Vec3;
use vinecs::TriMesh;

use crate::error::CaptureError;

/// Writes skinning weights `[N, J]` as a float32 `.npy` file.
pub fn write_weights(path: &Path, weights: &[f32], joints: usize) -> Result<(), CaptureError> {
    use npyz::WriterBuilder;
    let rows = (weights.len() / joints.max(1)) as u64;
    let mut bytes = Vec::new();
    let mut writer = npyz::WriteOptions::new()
        .default_dtype()
        .shape(&[rows, joints as u64])
        .writer(&mut bytes)
        .begin_nd()
        .map_err(|e| CaptureError::content(path, format!("cannot encode .npy: {e}")))?;
    writer
        .extend(weights.iter().copied())
        .map_err(|e| CaptureError::content(path, format!("cannot encode .npy: {e}")))?;
    writer.finish().map_err(|e| CaptureError::content(path, format!("cannot encode .npy: {e}")))?;
    std::fs::write(path, bytes).map_err(|e| CaptureError::io(path, e))
}

/// The .npy preamble checked before a reader trusts it: the magic, a known version, and a
/// header length (2 bytes in version 1, 4 in versions 2 and 3) within the file, since the
/// `npyz` reader allocates what that length claims (a fuzz finding: 1.6 GB for a 148-byte
/// file).
fn check_npy_preamble(bytes: &[u8]) -> Result<(), String> {
    if bytes.len() < 10 || &bytes[..6] != b"\x93NUMPY" {
        return Err("not a .npy file (no \\x93NUMPY magic)".into());
    }
    let (start, length) = match bytes[6] {
        1 => (10, u16::from_le_bytes([bytes[8], bytes[9]]) as usize),
        2 | 3 if bytes.len() >= 12 => (12, u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize),
        version => return Err(format!("not a .npy file of a known version (version {version})")),
    };
    match start + length <= bytes.len() {
        true => Ok(()),
        false => Err(format!("the .npy header claims {length} bytes, but the file has {}", bytes.len())),
    }
}

/// An .npy file's reader, after its preamble was checked: what every .npy reader of ours opens
/// files with.
pub fn open_npy(bytes: &[u8]) -> Result<npyz::NpyFile<&[u8]>, String> {
    check_npy_preamble(bytes)?;
    npyz::NpyFile::new(bytes).map_err(|e| format!("not a .npy file: {e}"))
}

/// Reads skinning weights `[N, J]` from a float32 `.npy` file, checking the shape, that every
/// weight is finite and non-negative, and that every row sums to one.
pub fn read_weights(path: &Path, rows: usize, joints: usize) -> Result<Vec<f32>, CaptureError> {
    let bytes = std::fs::read(path).map_err(|e| CaptureError::io(path, e))?;
    let file = open_npy(&bytes).map_err(|e| CaptureError::content(path, e))?;
    if file.shape() != [rows as u64, joints as u64] {
        return Err(CaptureError::content(
            path,
            format!(
                "expected weights of shape [{rows}, {joints}] (template vertices, skeleton joints), found {:?}",
                file.shape()
            ),
        ));
    }
    let weights: Vec<f32> =
        file.into_vec::<f32>().map_err(|e| CaptureError::content(path, format!("expected float32 weights: {e}")))?;
    if let Some(i) = weights.iter().position(|w| !w.is_finite() || *w < 0.0) {
        return Err(CaptureError::content(
            path,
            format!(
                "row {}, joint {}: weight {}; expected finite non-negative weights",
                i / joints.max(1),
                i % joints.max(1),
                weights[i]
            ),
        ));
    }
    // Skinning weights blend the joints' transforms: a row that does not sum to one scales
    // the vertex towards the origin (or away from it).
    if let Some((v, sum)) = weights
        .chunks(joints.max(1))
        .map(|row| row.iter().sum::<f32>())
        .enumerate()
        .find(|(_, sum)| (sum - 1.0).abs() > 1e-3)
    {
        return Err(CaptureError::content(
            path,
            format!("row {v} sums to {sum}; expected rows that sum to 1 (to 1e-3)"),
        ));
    }
    Ok(weights)
}

/// Weights from `path` on the vertices of `source` (checked against its vertex count and
/// `joints`), carried to `points` near its surface by closest surface point.
pub fn read_weights_onto(
    path: &Path,
    source: &TriMesh,
    joints: usize,
    points: &[Vec3],
) -> Result<Vec<f32>, CaptureError> {
    let weights = read_weights(path, source.vertex_count(), joints)?;
    vinecs::weight_transfer::transfer_weights(source, &weights, joints, points)
        .map_err(|e| CaptureError::content(path, format!("cannot carry the weights onto the template: {e}")))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A fuzz finding: a version-3 preamble whose header length claims 1.6 GB.
    #[test]
    fn a_header_length_beyond_the_file_is_refused_before_reading() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("w.npy");
        write_weights(&path, &[0.25, 0.75, 1.0, 0.0], 2).unwrap();
        let mut bytes = std::fs::read(&path).unwrap();
        bytes.splice(6..10, [3, 0, 0x3a, 0x20]);
        bytes.splice(10..10, [0x46, 0x61]);
        std::fs::write(&path, &bytes).unwrap();
        let err = read_weights(&path, 2, 2).unwrap_err().to_string();
        assert!(err.contains("w.npy") && err.contains("header claims"), "{err}");
    }

    #[test]
    fn rows_that_do_not_sum_to_one_are_named() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("w.npy");
        write_weights(&path, &[0.25, 0.75, 1.0, 0.0], 2).unwrap();
        assert_eq!(read_weights(&path, 2, 2).unwrap(), vec![0.25, 0.75, 1.0, 0.0]);
        // A vertex bound to no joint (an unskinned vertex of a rig), and one counted twice.
        for (values, row, sum) in [([0.25, 0.75, 0.0, 0.0], 1, "0"), ([0.5, 1.5, 1.0, 0.0], 0, "2")] {
            write_weights(&path, &values, 2).unwrap();
            let err = read_weights(&path, 2, 2).unwrap_err().to_string();
            assert!(err.contains("w.npy") && err.contains(&format!("row {row} sums to {sum}")), "{err}");
        }
    }
}
