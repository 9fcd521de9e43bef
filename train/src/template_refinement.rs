//! Template refinement: a template reconstructed from the canonical frame alone carries that
//! frame's errors (concavities no silhouette of it shows, surface a pixel off), and the
//! skinning cannot undo them. When `template_refinement` applies, stage 1 learns per-vertex
//! canonical offsets beside SkinNet, `x' = x + d`, from the silhouettes of every training
//! frame (each pose shows the body from other directions); the Laplacian term keeps
//! regularising the weights on the template as given, the offsets have a smoothness term of
//! their own. After stage 1 the offsets are baked into the run's `character/template.obj`
//! (the template as prepared is kept as `template_unrefined.obj`), so that the later stages,
//! `eval`, `export` and the runtime all see the corrected template and nothing else changes.

use std::path::Path;

use anyhow::Context;
use glam::Vec3;
use serde::{Deserialize, Serialize};
use vinecs::TriMesh;
use vinecs::mesh_io::{read_mesh, write_mesh};
use vinecs_datasets::Capture;
use vinecs_models::nets::TemplateOffsets;

use crate::character_dir::CharacterDir;
use crate::config::{TemplateRefinementMode, TrainConfig};

/// Whether a run with `config` on `capture` learns template offsets.
pub fn refines(config: &TrainConfig, capture: &Capture) -> bool {
    match config.template_refinement.mode {
        TemplateRefinementMode::Auto => !capture.template_path().exists(),
        TemplateRefinementMode::On => true,
        TemplateRefinementMode::Off => false,
    }
}

/// How far the baked offsets moved the template (`train_summary.json`).
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq)]
pub struct RefinementReport {
    pub vertices: usize,
    /// Mean and largest offset length, metres.
    pub mean_offset: f32,
    pub max_offset: f32,
}

impl RefinementReport {
    fn between(before: &[Vec3], after: &[Vec3]) -> RefinementReport {
        let lengths: Vec<f32> = before.iter().zip(after).map(|(a, b)| a.distance(*b)).collect();
        RefinementReport {
            vertices: lengths.len(),
            mean_offset: lengths.iter().sum::<f32>() / lengths.len().max(1) as f32,
            max_offset: lengths.iter().copied().fold(0.0, f32::max),
        }
    }

    /// The refinement of the character in `dir`, if its template was refined.
    pub fn of_character(dir: &Path) -> anyhow::Result<Option<RefinementReport>> {
        let unrefined = CharacterDir::new(dir).unrefined_template();
        if !unrefined.exists() {
            return Ok(None);
        }
        let before = read(&unrefined)?;
        let after = read(&CharacterDir::new(dir).template())?;
        Ok(Some(RefinementReport::between(&before.positions, &after.positions)))
    }
}

fn read(path: &Path) -> anyhow::Result<TriMesh> {
    read_mesh(path).map_err(|e| anyhow::anyhow!("{}: cannot read: {e}", path.display()))
}

/// Writes the template in `dir` corrected by `offsets` as `template.obj`, keeping the template
/// as prepared in `template_unrefined.obj`. Always adds the offsets to the unrefined template,
/// so baking twice (a run resumed after a bake whose checkpoint was not yet written) gives the
/// same file.
pub fn bake(dir: &Path, offsets: &TemplateOffsets) -> anyhow::Result<RefinementReport> {
    let unrefined = CharacterDir::new(dir).unrefined_template();
    let template = CharacterDir::new(dir).template();
    if !unrefined.exists() {
        let partial = dir.join("template_unrefined.partial.obj");
        std::fs::copy(&template, &partial).with_context(|| format!("{}: cannot copy", template.display()))?;
        std::fs::rename(&partial, &unrefined).with_context(|| format!("{}: cannot write", unrefined.display()))?;
    }
    let mut mesh = read(&unrefined)?;
    let values: Vec<f32> = offsets
        .offsets
        .val()
        .into_data()
        .try_into_vec::<f32>()
        .map_err(|e| anyhow::anyhow!("reading the template offsets: {e:?}"))?;
    anyhow::ensure!(
        values.len() == mesh.vertex_count() * 3,
        "{}: {} vertices, but the template offsets are for {}",
        unrefined.display(),
        mesh.vertex_count(),
        values.len() / 3
    );
    if let Some(bad) = values.iter().find(|v| !v.is_finite()) {
        anyhow::bail!("the learned template offsets hold {bad}; expected finite numbers");
    }
    let before = mesh.positions.clone();
    for (p, d) in mesh.positions.iter_mut().zip(values.chunks(3)) {
        *p += Vec3::new(d[0], d[1], d[2]);
    }
    mesh.compute_normals();
    let partial = dir.join("template.partial.obj");
    write_mesh(&partial, &mesh).map_err(|e| anyhow::anyhow!("{}: cannot write: {e}", partial.display()))?;
    std::fs::rename(&partial, &template).with_context(|| format!("{}: cannot write", template.display()))?;
    Ok(RefinementReport::between(&before, &mesh.positions))
}

#[cfg(test)]
mod tests {
    use super::*;
    use vinecs_models::burn::module::Param;
    use vinecs_models::burn::tensor::{Tensor, TensorData};

    #[test]
    fn baking_adds_the_offsets_to_the_unrefined_template_however_often_it_runs() {
        let dir = tempfile::tempdir().unwrap();
        let mesh = TriMesh {
            positions: vec![Vec3::ZERO, Vec3::X, Vec3::Y],
            faces: vec![[0, 1, 2]],
            colors: None,
            normals: None,
        };
        write_mesh(&CharacterDir::new(dir.path()).template(), &mesh).unwrap();
        assert_eq!(RefinementReport::of_character(dir.path()).unwrap(), None);
        let device = vinecs_models::ComputeDevice::default_compiled().burn_device().unwrap();
        let values = vec![0.0, 0.0, 0.01, 0.0, 0.0, 0.02, 0.0, 0.0, 0.03];
        let offsets = TemplateOffsets {
            offsets: Param::from_tensor(Tensor::from_data(TensorData::new(values, [3, 3]), &device)),
        };
        let first = bake(dir.path(), &offsets).unwrap();
        let once = read(&CharacterDir::new(dir.path()).template()).unwrap();
        let second = bake(dir.path(), &offsets).unwrap();
        assert_eq!(read(&CharacterDir::new(dir.path()).template()).unwrap().positions, once.positions, "baked twice");
        assert_eq!(first, second);
        assert!((once.positions[2].z - 0.03).abs() < 1e-6 && once.positions[1] == Vec3::new(1.0, 0.0, 0.02));
        assert!((first.mean_offset - 0.02).abs() < 1e-6 && (first.max_offset - 0.03).abs() < 1e-6);
        assert_eq!(read(&CharacterDir::new(dir.path()).unrefined_template()).unwrap().positions, mesh.positions);
        assert_eq!(RefinementReport::of_character(dir.path()).unwrap(), Some(first));

        let wrong = TemplateOffsets::zeros(2, &device);
        let error = bake(dir.path(), &wrong).unwrap_err().to_string();
        assert!(error.contains("3 vertices") && error.contains("for 2"), "{error}");
    }
}
