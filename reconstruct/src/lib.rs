//! Template reconstruction (Sec. 3.1) for captures that come without a template: the
//! canonical frame's surface from its images and masks alone.
//!
//! 1. `visual_hull`: the silhouettes' intersection as a signed distance grid.
//! 2. `refine`: that distance refined by NeuS volume rendering of an explicit grid against
//!    the images (the concavities silhouettes cannot carve).
//! 3. `surface`: the zero level set as a closed mesh.
//!
//! [`reconstruct`] runs the three; [`cached_template`] is what `prepare` calls.

pub mod cache;
pub mod figure;
pub mod frame_choice;
pub mod grid;
pub mod neus;
pub mod refine;
pub mod regularizers;
pub mod surface;
pub mod views;
pub mod visual_hull;

use std::time::Instant;

use serde::{Deserialize, Serialize};
use vinecs::TriMesh;
use vinecs_datasets::Capture;

pub use cache::cached_template;
use grid::GridShape;
use refine::{LevelReport, RefineOptions};

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ReconstructOptions {
    /// Frame to reconstruct; when absent, the capture's canonical frame, unless the capture has
    /// no template and the canonical frame's limbs come close ([`frame_choice::choose_frame`]).
    pub frame: Option<u32>,
    /// Nodes along the longest side of the subject's box at the finest level.
    pub resolution: u32,
    /// Views a point may be outside of and still be in the hull. 1 survives one view's
    /// faulty mask, but with 8 views it also keeps what only one view carves (the hull of the
    /// default capture goes from 0.91 to 1.85 cm Chamfer), so the default is 0: empty and
    /// full masks are left out instead (`views.rs`).
    pub hull_tolerance: usize,
    /// Iterations of each level.
    pub iterations: usize,
    pub refine: RefineOptions,
}

impl Default for ReconstructOptions {
    fn default() -> Self {
        ReconstructOptions {
            frame: None,
            resolution: 128,
            hull_tolerance: 0,
            iterations: 600,
            refine: RefineOptions::default(),
        }
    }
}

impl ReconstructOptions {
    /// The frame these options reconstruct of `capture`.
    pub fn frame_of(&self, capture: &Capture) -> u32 {
        match self.frame {
            Some(frame) => frame,
            // A template is in the canonical pose: that is the frame to compare with it.
            None if capture.template_path().exists() => capture.subject.canonical_frame,
            None => frame_choice::choose_frame(capture).frame,
        }
    }

    /// Coarse to fine: 64, then doubling (capped at `resolution`) up to `resolution`.
    pub fn levels(&self) -> Vec<(u32, usize)> {
        let mut levels = Vec::new();
        let mut r = 64.min(self.resolution);
        while r < self.resolution {
            levels.push((r, self.iterations));
            r = (2 * r).min(self.resolution);
        }
        levels.push((self.resolution, self.iterations));
        levels
    }

    /// Every field in its range (the flags' names for those a flag sets, the fields' for the
    /// rest of an `--options` file).
    pub fn validate(&self) -> Result<(), String> {
        if !(16..=512).contains(&self.resolution) {
            return Err(format!("--resolution must be in 16..=512 nodes, got {}", self.resolution));
        }
        // 0 iterations: the visual hull alone.
        if self.iterations > 100_000 {
            return Err(format!("--iterations must be at most 100000, got {}", self.iterations));
        }
        self.refine.validate()
    }

    /// The hull tolerance against the views that constrain the reconstruction: a point may
    /// be outside at most a quarter of them, or the hull keeps what most views carve away
    /// (with 8 views a tolerance of 100 keeps the whole box, a surface 72 cm off).
    pub fn check_hull_tolerance(&self, views: usize) -> Result<(), String> {
        let limit = views / 4;
        match self.hull_tolerance <= limit {
            true => Ok(()),
            false => Err(format!(
                "--hull-tolerance {}: at most {limit} with {views} views (a quarter of them), or the hull keeps what most views carve away",
                self.hull_tolerance
            )),
        }
    }
}

#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct ReconstructReport {
    pub frame: u32,
    pub views_used: Vec<String>,
    pub box_min: [f32; 3],
    pub box_max: [f32; 3],
    pub hull_seconds: f64,
    pub refine_seconds: f64,
    pub mesh_seconds: f64,
    pub levels: Vec<LevelReport>,
    pub hull_vertices: usize,
    pub refined_vertices: usize,
}

pub struct Reconstruction {
    pub hull: TriMesh,
    /// The refined surface, coloured from the learned colour grid.
    pub mesh: TriMesh,
    pub report: ReconstructReport,
}

#[derive(Debug, thiserror::Error)]
pub enum ReconstructError {
    #[error(transparent)]
    Views(#[from] views::ViewError),
    #[error(transparent)]
    Hull(#[from] visual_hull::HullError),
    #[error(transparent)]
    Surface(#[from] surface::SurfaceError),
    #[error("{0}")]
    Options(String),
    #[error("frame {0} has no pose in the capture (skeleton/poses)")]
    NoPose(u32),
}

/// Reconstructs the surface of one frame of `capture`.
pub fn reconstruct(
    capture: &Capture,
    options: &ReconstructOptions,
    progress: &indicatif::ProgressBar,
) -> Result<Reconstruction, ReconstructError> {
    options.validate().map_err(ReconstructError::Options)?;
    let frame = options.frame_of(capture);
    if frame != capture.subject.canonical_frame && options.frame.is_none() {
        tracing::info!("{}", frame_choice::choose_frame(capture).describe());
    }
    let pose = capture.pose(frame).ok_or(ReconstructError::NoPose(frame))?;
    let started = Instant::now();
    let views = views::load_views(capture, frame)?;
    options.check_hull_tolerance(views.len()).map_err(ReconstructError::Options)?;
    let joints = capture.skeleton.joint_positions(pose);
    let (lo, hi) = visual_hull::subject_box(&views, &joints, frame, options.hull_tolerance)?;
    for name in visual_hull::views_missing_box(&views, lo, hi) {
        tracing::warn!(
            "camera {name} does not see the subject's box in frame {frame}; it does not constrain the reconstruction"
        );
    }
    let shape = GridShape::covering(lo, hi, 64.min(options.resolution));
    let hull_sdf = visual_hull::hull_grid(&views, &shape, options.hull_tolerance);
    let fine = shape.with_resolution(options.resolution);
    let hull_fine = visual_hull::hull_grid(&views, &fine, options.hull_tolerance);
    let hull = surface::extract_surface(&hull_fine, &fine, "visual hull")?;
    let hull_seconds = started.elapsed().as_secs_f64();
    tracing::info!("visual hull: {} vertices in {hull_seconds:.1} s", hull.vertex_count());

    let started = Instant::now();
    let refine_options = RefineOptions { levels: options.levels(), ..options.refine.clone() };
    let total: usize = refine_options.levels.iter().map(|l| l.1).sum();
    progress.set_length(total as u64);
    let (field, levels) = refine::refine(&views, &hull_sdf, &shape, options.hull_tolerance, &refine_options, progress);
    let refine_seconds = started.elapsed().as_secs_f64();

    let started = Instant::now();
    let mut mesh = surface::extract_surface(&field.sdf, &field.shape, "refined surface")?;
    let colours = mesh
        .positions
        .iter()
        .map(|&p| field.colour_at(&field.shape.corners(p)).clamp(glam::Vec3::ZERO, glam::Vec3::ONE))
        .collect();
    mesh.colors = Some(colours);
    let mesh_seconds = started.elapsed().as_secs_f64();
    let report = ReconstructReport {
        frame,
        views_used: views.iter().map(|v| v.camera.name.clone()).collect(),
        box_min: lo.to_array(),
        box_max: hi.to_array(),
        hull_seconds,
        refine_seconds,
        mesh_seconds,
        levels,
        hull_vertices: hull.vertex_count(),
        refined_vertices: mesh.vertex_count(),
    };
    Ok(Reconstruction { hull, mesh, report })
}

/// Chamfer distance (M2S + S2M, cm; the evaluation's metric) of the hull and of the refined
/// surface to a true surface.
pub fn chamfer_to_truth(r: &Reconstruction, truth: &TriMesh) -> Result<(f64, f64), vinecs::raycast::RaycastError> {
    use vinecs::closest_point::SurfaceQuery;
    use vinecs::surface_metrics::{SAMPLES_PER_SQUARE_METRE, compare, sample_surface};
    let query = SurfaceQuery::new(truth)?;
    let truth_samples = sample_surface(truth, SAMPLES_PER_SQUARE_METRE, 7);
    let chamfer = |mesh: &TriMesh| -> Result<f64, vinecs::raycast::RaycastError> {
        let samples = sample_surface(mesh, SAMPLES_PER_SQUARE_METRE, 11);
        Ok(compare(mesh, &samples, &query, &truth_samples)?.chamfer)
    };
    Ok((chamfer(&r.hull)?, chamfer(&r.mesh)?))
}
