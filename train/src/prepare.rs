//! The canonical character of Sec. 3.1: the capture's template welded and decimated to N
//! vertices, initial skinning weights by bone heat, parsing labels by majority vote over the
//! views that see each vertex, vertex colours from the canonical frame's images, and the
//! geodesic distances the skinning regulariser needs (Eq. 7, 8).

use std::path::{Path, PathBuf};

use glam::{Vec2, Vec3};
use vinecs::TriMesh;
use vinecs::bone_heat::{BoneHeatOptions, BoneHeatReport, argmax_joints, bone_heat_weights};
use vinecs::decimate::{decimate, weld};
use vinecs::geodesic::HeatGeodesics;
use vinecs::mesh_io::{read_mesh, write_mesh};
use vinecs::raycast::RayScene;
use vinecs::visibility::visibility_masks;
use vinecs_datasets::weights_file::read_weights_onto;
use vinecs_datasets::{Capture, KeyOptions};
use vinecs_reconstruct::frame_choice::choose_frame;
use vinecs_reconstruct::{ReconstructOptions, cached_template};

use crate::character_dir::CharacterDir;

/// Label stored for vertices no parsing map could label.
pub const UNLABELLED: u8 = u8::MAX;
/// A vertex is rigid when its largest initial weight exceeds this (u in Eq. 9).
pub const RIGID_THRESHOLD: f32 = 0.95;

#[derive(Clone, Debug, serde::Serialize, serde::Deserialize, PartialEq)]
pub struct PrepareOptions {
    /// Vertex count of the decimated template (N).
    pub vertices: usize,
    pub bone_heat: BoneHeatOptions,
    /// Initial weights `[V, J]` (float32 `.npy`) on the vertices of the capture's
    /// `template/mesh.obj`, carried to the prepared template by closest surface point instead
    /// of bone heat: an artist's rig, or another tool's skinning.
    #[serde(default)]
    pub initial_weights: Option<PathBuf>,
    /// How the template is reconstructed when the capture has none.
    #[serde(default)]
    pub reconstruct: ReconstructOptions,
    /// The keying as characters of earlier builds recorded it, here (read, never written: see
    /// [`CharacterSummary::key`]).
    #[serde(default, rename = "key", skip_serializing)]
    pub recorded_key: Option<KeyOptions>,
}

impl Default for PrepareOptions {
    fn default() -> Self {
        PrepareOptions {
            vertices: 5000,
            bone_heat: BoneHeatOptions::default(),
            initial_weights: None,
            reconstruct: ReconstructOptions::default(),
            recorded_key: None,
        }
    }
}

/// How each parsing label was decided.
#[derive(Clone, Copy, Debug, Default, serde::Serialize, serde::Deserialize, PartialEq)]
pub struct LabelReport {
    /// Majority of the views that see the vertex.
    pub voted: usize,
    /// Seen by no view with a label: taken from the nearest voted neighbour along the surface.
    pub propagated: usize,
    /// No parsing maps in the capture, or no vertex of the component was seen.
    pub unlabelled: usize,
}

/// Everything the later stages need about the character, at the decimated resolution.
pub struct PreparedCharacter {
    /// Decimated template in the canonical pose, with colours.
    pub template: TriMesh,
    /// Initial weights `[N, J]`.
    pub weights: Vec<f32>,
    pub bone_heat: BoneHeatReport,
    /// Parsing label id per vertex ([`UNLABELLED`] when unknown).
    pub labels: Vec<u8>,
    pub label_names: Vec<String>,
    pub label_report: LabelReport,
    /// Skin set G of the part-wise regulariser (label `skin`).
    pub skin: Vec<bool>,
    /// Rigid set R: skin vertices whose largest initial weight exceeds [`RIGID_THRESHOLD`].
    pub rigid: Vec<bool>,
    /// Geodesic distance `[J][N]` from each vertex to the set `A_j` of vertices whose largest
    /// initial weight is joint j (Eq. 8); unreachable entries hold `max_geodesic`.
    pub geodesic: Vec<Vec<f32>>,
    /// `d_geomax` of Eq. 7: the largest finite geodesic distance.
    pub max_geodesic: f32,
    /// Number of views in which each vertex is visible in the canonical frame.
    pub visible_views: Vec<u32>,
}

#[derive(Debug, thiserror::Error)]
pub enum PrepareError {
    #[error(transparent)]
    Capture(#[from] vinecs_datasets::CaptureError),
    #[error("template reconstruction: {0}")]
    Reconstruct(#[from] vinecs_reconstruct::cache::CacheError),
    #[error("{path}: initial weights are given on the capture's template, but the capture has none")]
    WeightsWithoutTemplate { path: PathBuf },
    #[error("{path}: {message}")]
    Template { path: PathBuf, message: String },
    #[error("{0}")]
    ReconstructionFrame(String),
    #[error("--vertices must be at least 100, got {0}")]
    TooFewVertices(usize),
    #[error("ray casting: {0}")]
    Raycast(#[from] vinecs::raycast::RaycastError),
    #[error("bone heat: {0}")]
    BoneHeat(#[from] vinecs::bone_heat::BoneHeatError),
    #[error("geodesics: {0}")]
    Geodesic(#[from] vinecs::laplacian::FactorError),
    #[error("{path}: {message}")]
    Write { path: PathBuf, message: String },
}

/// A template that cannot be a closed surface is refused; one whose extent or place differs
/// from the canonical frame's skeleton by far (other units, another world frame) gets the
/// warning returned, since bone heat would then weight every vertex by the nearest of
/// far-away bones.
pub fn check_template_against_skeleton(capture: &Capture, template: &TriMesh) -> Result<Option<String>, PrepareError> {
    let path = capture.template_path();
    let path = if path.exists() { path } else { capture.root.join("cache").join("template").join("mesh.obj") };
    // A closed surface has at least a tetrahedron's 4 vertices and 4 triangles.
    if template.vertex_count() < 4 || template.faces.len() < 4 {
        return Err(PrepareError::Template {
            path,
            message: format!(
                "{} vertices and {} triangles after welding seams; expected a closed body surface",
                template.vertex_count(),
                template.faces.len()
            ),
        });
    }
    let joints = capture.skeleton.joint_positions(capture.canonical_pose());
    let box_of = |points: &[Vec3]| {
        points
            .iter()
            .fold((Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)), |(lo, hi), &p| (lo.min(p), hi.max(p)))
    };
    let (t_lo, t_hi) = box_of(&template.positions);
    let (j_lo, j_hi) = box_of(&joints);
    let (t_size, j_size) = ((t_hi - t_lo).length(), (j_hi - j_lo).length());
    let inside =
        joints.iter().filter(|j| j.cmpge(t_lo - 0.1 * t_size).all() && j.cmple(t_hi + 0.1 * t_size).all()).count();
    if (joints.len() > 1 && !(0.2..=5.0).contains(&(t_size / j_size.max(1e-9)))) || inside * 2 < joints.len() {
        return Ok(Some(format!(
            "{}: the template's box ({:.3} m across) and the canonical frame's skeleton ({:.3} m across, {} of {} joints inside the template's box) do not match; is the template in metres, in the pose of canonical_frame and the world frame of cameras.json?",
            path.display(),
            t_size,
            j_size,
            inside,
            joints.len()
        )));
    }
    Ok(None)
}

/// `capture` in the canonical frame its character is prepared in
/// ([`canonical_frame_to_prepare`]).
pub fn settle_canonical_frame(capture: Capture, options: &PrepareOptions) -> Result<Capture, PrepareError> {
    let frame = canonical_frame_to_prepare(&capture, options)?;
    Ok(capture.with_canonical_frame(frame)?)
}

/// The canonical frame `capture`'s character is prepared in. A capture with a template keeps
/// its own (the template is in that pose). Without one the template's pose is ours to choose:
/// `options.reconstruct.frame` when given (a training frame or the canonical frame; test
/// frames must not shape the template), otherwise the canonical frame unless its limbs come
/// close ([`choose_frame`]), with a warning when it moves.
pub fn canonical_frame_to_prepare(capture: &Capture, options: &PrepareOptions) -> Result<u32, PrepareError> {
    let canonical = capture.subject.canonical_frame;
    let subject = capture.root.join("subject.json");
    if capture.template_path().exists() {
        if let Some(frame) = options.reconstruct.frame.filter(|&f| f != canonical) {
            return Err(PrepareError::ReconstructionFrame(format!(
                "--reconstruct-frame {frame}: the capture has a template ({}) in the pose of its canonical frame {canonical} ({}); the flag is for captures without one",
                capture.template_path().display(),
                subject.display()
            )));
        }
        return Ok(canonical);
    }
    let frame = match options.reconstruct.frame {
        Some(frame) => {
            if frame != canonical && !capture.subject.train.contains(&frame) {
                return Err(PrepareError::ReconstructionFrame(format!(
                    "--reconstruct-frame {frame}: expected a training frame or the canonical frame {canonical} of {}; a test frame's images must not shape the template it is evaluated with",
                    subject.display()
                )));
            }
            tracing::info!("the template is reconstructed from frame {frame}, the run's canonical frame");
            frame
        }
        None => {
            let choice = choose_frame(capture);
            match choice.moved() {
                true => tracing::warn!("{}", choice.describe()),
                false => tracing::info!("{}", choice.describe()),
            }
            choice.frame
        }
    };
    Ok(frame)
}

/// Prepares the canonical character of `capture` (its canonical frame settled by
/// [`settle_canonical_frame`] when it has no template).
pub fn prepare(capture: &Capture, options: &PrepareOptions) -> Result<PreparedCharacter, PrepareError> {
    if options.vertices < 100 {
        return Err(PrepareError::TooFewVertices(options.vertices));
    }
    let raw = match capture.template()? {
        Some(mesh) => mesh,
        None => {
            if let Some(path) = &options.initial_weights {
                return Err(PrepareError::WeightsWithoutTemplate { path: path.clone() });
            }
            // The template is reconstructed in the canonical pose, whatever chose that frame.
            if let Some(frame) = options.reconstruct.frame.filter(|&f| f != capture.subject.canonical_frame) {
                return Err(PrepareError::ReconstructionFrame(format!(
                    "reconstruct.frame {frame} is not the canonical frame {}: settle_canonical_frame makes the frame to reconstruct the canonical one first",
                    capture.subject.canonical_frame
                )));
            }
            let reconstruct =
                ReconstructOptions { frame: Some(capture.subject.canonical_frame), ..options.reconstruct.clone() };
            cached_template(capture, &reconstruct, true)?
        }
    };
    let welded = weld(&raw).mesh;
    if let Some(warning) = check_template_against_skeleton(capture, &welded)? {
        tracing::warn!("{warning}");
    }
    let mut template = decimate(&welded, options.vertices).mesh;
    template.compute_normals();
    let n = template.vertex_count();
    tracing::info!(
        "template: {} vertices ({} after welding seams), decimated to {n}",
        raw.vertex_count(),
        welded.vertex_count()
    );

    let skeleton = &capture.skeleton;
    let joints = skeleton.joint_positions(capture.canonical_pose());
    let scene = RayScene::new(&template)?;
    let (weights, bone_heat) = match &options.initial_weights {
        Some(path) => {
            let weights = read_weights_onto(path, &raw, skeleton.len(), &template.positions)?;
            tracing::info!(
                "initial weights from {} (on the capture's template), carried to the {n} prepared vertices",
                path.display()
            );
            (weights, BoneHeatReport::default())
        }
        None => {
            let (weights, report) = bone_heat_weights(&template, &scene, skeleton, &joints, &options.bone_heat)?;
            tracing::info!(
                "bone heat: {} heated, {} diffused, {} transferred from the nearest body surface",
                report.heated,
                report.diffused,
                report.transferred
            );
            (weights, report)
        }
    };

    let normals = template.normals.clone().expect("computed above");
    let visibility = visibility_masks(&template.positions, &normals, &scene, &capture.cameras);
    let visible_views: Vec<u32> = (0..n).map(|v| visibility.iter().filter(|m| m[v]).count() as u32).collect();

    let frame = capture.subject.canonical_frame;
    let colors = vertex_colors(capture, frame, &template, &normals, &visibility)?;
    template.colors = Some(colors);

    let (labels, label_report) = parsing_labels(capture, frame, &template, &visibility)?;
    let label_names = capture.subject.parsing_labels.clone().unwrap_or_default();
    let skin_id = label_names.iter().position(|l| l == "skin").map(|i| i as u8);
    let skin: Vec<bool> = labels.iter().map(|&l| Some(l) == skin_id).collect();
    let max_weight: Vec<f32> = weights.chunks(skeleton.len()).map(|r| r.iter().copied().fold(0.0, f32::max)).collect();
    let rigid: Vec<bool> = (0..n).map(|v| skin[v] && max_weight[v] > RIGID_THRESHOLD).collect();

    let owners = argmax_joints(&weights, skeleton.len());
    let sources: Vec<Vec<u32>> =
        (0..skeleton.len()).map(|j| (0..n as u32).filter(|&v| owners[v as usize] == j).collect()).collect();
    let mut geodesic = HeatGeodesics::new(&template)?.distances(&sources);
    let max_geodesic = geodesic.iter().flatten().copied().filter(|d| d.is_finite()).fold(0.0, f32::max);
    for row in &mut geodesic {
        row.iter_mut().filter(|d| !d.is_finite()).for_each(|d| *d = max_geodesic);
    }
    Ok(PreparedCharacter {
        template,
        weights,
        bone_heat,
        labels,
        label_names,
        label_report,
        skin,
        rigid,
        geodesic,
        max_geodesic,
        visible_views,
    })
}

fn bilinear(image: &image::RgbImage, p: Vec2) -> Vec3 {
    let (w, h) = (image.width() as i64, image.height() as i64);
    let (x, y) = (p.x - 0.5, p.y - 0.5);
    let (x0, y0) = (x.floor(), y.floor());
    let (fx, fy) = (x - x0, y - y0);
    let texel = |dx: i64, dy: i64| {
        let px = image.get_pixel((x0 as i64 + dx).clamp(0, w - 1) as u32, (y0 as i64 + dy).clamp(0, h - 1) as u32);
        Vec3::new(px.0[0] as f32, px.0[1] as f32, px.0[2] as f32) / 255.0
    };
    (texel(0, 0) * (1.0 - fx) + texel(1, 0) * fx) * (1.0 - fy) + (texel(0, 1) * (1.0 - fx) + texel(1, 1) * fx) * fy
}

/// Colour of each vertex from the views that see it, weighted by the cosine between its
/// normal and the ray to the camera. Unseen vertices keep the template's colour, or grey.
fn vertex_colors(
    capture: &Capture,
    frame: u32,
    mesh: &TriMesh,
    normals: &[Vec3],
    visibility: &[Vec<bool>],
) -> Result<Vec<Vec3>, PrepareError> {
    let n = mesh.vertex_count();
    let mut sum = vec![Vec3::ZERO; n];
    let mut weight = vec![0.0f32; n];
    for (c, camera) in capture.cameras.iter().enumerate() {
        let image = capture.image(c, frame)?;
        let eye = camera.centre();
        for v in (0..n).filter(|&v| visibility[c][v]) {
            let Some((pixel, _)) = camera.project(mesh.positions[v]) else {
                continue;
            };
            let cosine = normals[v].dot((eye - mesh.positions[v]).normalize()).max(0.0);
            sum[v] += bilinear(&image, pixel) * cosine;
            weight[v] += cosine;
        }
    }
    Ok((0..n)
        .map(|v| match (weight[v] > 1e-6, &mesh.colors) {
            (true, _) => sum[v] / weight[v],
            (false, Some(c)) => c[v],
            (false, None) => Vec3::splat(0.5),
        })
        .collect())
}

/// Majority label of each vertex over the views that see it in the canonical frame; unseen
/// vertices take the label of the nearest voted vertex along the mesh (breadth first).
fn parsing_labels(
    capture: &Capture,
    frame: u32,
    mesh: &TriMesh,
    visibility: &[Vec<bool>],
) -> Result<(Vec<u8>, LabelReport), PrepareError> {
    let n = mesh.vertex_count();
    let mut report = LabelReport::default();
    if !capture.has_parsing {
        report.unlabelled = n;
        return Ok((vec![UNLABELLED; n], report));
    }
    let label_count = capture.subject.parsing_labels.as_ref().map_or(0, Vec::len);
    let mut votes = vec![vec![0u32; label_count]; n];
    for (c, camera) in capture.cameras.iter().enumerate() {
        let Some(map) = capture.parsing(c, frame)? else {
            continue;
        };
        for v in (0..n).filter(|&v| visibility[c][v]) {
            let Some((pixel, _)) = camera.project(mesh.positions[v]) else {
                continue;
            };
            let (x, y) = (pixel.x.floor() as u32, pixel.y.floor() as u32);
            if x < map.width() && y < map.height() {
                votes[v][map.get_pixel(x, y).0[0] as usize] += 1;
            }
        }
    }
    // Background votes come from silhouette edges; a vertex is labelled by its body votes.
    let background = capture.subject.parsing_labels.as_ref().and_then(|l| l.iter().position(|x| x == "background"));
    let mut labels: Vec<u8> = votes
        .iter()
        .map(|v| {
            let best = v.iter().enumerate().filter(|(i, _)| Some(*i) != background).max_by_key(|(_, c)| **c);
            match best {
                Some((label, &count)) if count > 0 => label as u8,
                _ => UNLABELLED,
            }
        })
        .collect();
    report.voted = labels.iter().filter(|&&l| l != UNLABELLED).count();
    let rings = vinecs::topology::one_ring(mesh);
    let mut frontier: std::collections::VecDeque<usize> = (0..n).filter(|&v| labels[v] != UNLABELLED).collect();
    while let Some(v) = frontier.pop_front() {
        for &w in &rings[v] {
            if labels[w as usize] == UNLABELLED {
                labels[w as usize] = labels[v];
                report.propagated += 1;
                frontier.push_back(w as usize);
            }
        }
    }
    report.unlabelled = n - report.voted - report.propagated;
    Ok((labels, report))
}

fn npy_error(path: &Path) -> impl Fn(std::io::Error) -> PrepareError + '_ {
    move |e| PrepareError::Write { path: path.to_path_buf(), message: e.to_string() }
}

fn write_npy<T: npyz::Serialize + npyz::AutoSerialize + Copy>(
    path: &Path,
    shape: &[u64],
    data: &[T],
) -> Result<(), PrepareError> {
    use npyz::WriterBuilder;
    let mut file = std::io::BufWriter::new(std::fs::File::create(path).map_err(npy_error(path))?);
    let mut writer =
        npyz::WriteOptions::new().default_dtype().shape(shape).writer(&mut file).begin_nd().map_err(npy_error(path))?;
    writer.extend(data.iter().copied()).map_err(npy_error(path))?;
    writer.finish().map_err(npy_error(path))
}

/// Summary written as `character.json`.
#[derive(serde::Serialize, serde::Deserialize, Clone, Debug, PartialEq)]
pub struct CharacterSummary {
    pub capture: String,
    pub vertices: usize,
    pub joints: Vec<String>,
    pub options: PrepareOptions,
    pub bone_heat: BoneHeatReport,
    pub labels: Vec<String>,
    pub label_report: LabelReport,
    pub skin_vertices: usize,
    pub rigid_vertices: usize,
    pub max_geodesic: f32,
    pub vertices_seen_by_no_view: usize,
    /// The frame whose pose the template is in: the capture's canonical frame, or the one
    /// chosen for a reconstructed template ([`settle_canonical_frame`]). Absent in characters
    /// prepared before it was recorded, which are in the capture's canonical pose.
    #[serde(default)]
    pub canonical_frame: Option<u32>,
    /// How the capture's masks were keyed from its images, where it has no `masks/` (the
    /// capture's [`KeyOptions`]); absent where the masks were read, and in characters prepared
    /// before it was recorded (keyed by the defaults).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub key: Option<KeyOptions>,
}

impl PreparedCharacter {
    /// Writes `template.obj`, `weights.npy` [N, J], `labels.npy` [N] (255 = unknown),
    /// `skin.npy` / `rigid.npy` [N] (0/1), `geodesic.npy` [J, N] and `character.json`.
    pub fn write(
        &self,
        dir: &Path,
        capture: &Capture,
        options: &PrepareOptions,
    ) -> Result<CharacterSummary, PrepareError> {
        std::fs::create_dir_all(dir).map_err(npy_error(dir))?;
        let n = self.template.vertex_count() as u64;
        let j = capture.skeleton.len() as u64;
        let files = CharacterDir::new(dir);
        let path = files.template();
        write_mesh(&path, &self.template)
            .map_err(|e| PrepareError::Write { path: path.clone(), message: e.to_string() })?;
        write_npy(&files.weights(), &[n, j], &self.weights)?;
        write_npy(&files.labels(), &[n], &self.labels)?;
        write_npy(&files.skin(), &[n], &self.skin.iter().map(|&b| b as u8).collect::<Vec<_>>())?;
        write_npy(&files.rigid(), &[n], &self.rigid.iter().map(|&b| b as u8).collect::<Vec<_>>())?;
        write_npy(&files.geodesic(), &[j, n], &self.geodesic.concat())?;
        let summary = CharacterSummary {
            capture: capture.root.display().to_string(),
            vertices: n as usize,
            joints: capture.skeleton.joints.iter().map(|j| j.name.clone()).collect(),
            options: options.clone(),
            bone_heat: self.bone_heat,
            labels: self.label_names.clone(),
            label_report: self.label_report,
            skin_vertices: self.skin.iter().filter(|&&s| s).count(),
            rigid_vertices: self.rigid.iter().filter(|&&s| s).count(),
            max_geodesic: self.max_geodesic,
            vertices_seen_by_no_view: self.visible_views.iter().filter(|&&c| c == 0).count(),
            canonical_frame: Some(capture.subject.canonical_frame),
            key: (!capture.has_masks).then(|| *capture.key_options()),
        };
        let path = files.summary();
        std::fs::write(&path, serde_json::to_string_pretty(&summary).expect("serialisable"))
            .map_err(npy_error(&path))?;
        Ok(summary)
    }
}

/// Reads a template written by [`PreparedCharacter::write`] (for checks and later stages).
pub fn read_template(dir: &Path) -> Result<TriMesh, PrepareError> {
    let path = CharacterDir::new(dir).template();
    let mesh = read_mesh(&path).map_err(|e| PrepareError::Template { path: path.clone(), message: e.to_string() })?;
    match vinecs_datasets::capture::vertex_out_of_range(&mesh) {
        None => Ok(mesh),
        Some(message) => Err(PrepareError::Template { path, message }),
    }
}
