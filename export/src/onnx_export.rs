//! `export --format onnx`: a trained run as ONNX graphs (burn-onnx's exporter, opset 18,
//! weights embedded, a dynamic point axis), `character.json` (vinecs-runtime's manifest), the
//! template as PLY with AlbedoNet's colours, and its initial weights. A reader needs nothing
//! else: not the run, not the capture.

use std::path::{Path, PathBuf};

use anyhow::Context;
use burn_onnx::export::{AxisSpec, InputSpec, OnnxExporter};
use vinecs_datasets::Capture;
use vinecs_datasets::weights_file::write_weights;
use vinecs_models::burn::module::Module;
use vinecs_models::burn::nn::Linear;
use vinecs_models::burn::tensor::{Device, Tensor};
use vinecs_models::nets::skin_net::PRIOR_EPSILON;
use vinecs_models::nets::{
    AlbedoNet, MotionOffsetNet, MotionOffsetNetConfig, MotionOffsetPointHalf, OffsetSpace, PositionalEncoding,
    ShadowNet, SkinNet,
};
use vinecs_output::{Existing, StagedDir};
use vinecs_runtime::manifest::{
    self, Dimension, EncodingSpec, FORMAT, FORMAT_VERSION, GraphSpec, JointEntry, Manifest, MotionFeaturesSpec,
    MotionOffsetsSpec, NormalizedPoseSpec, PoseEntry, SkinningSpec, TemplateSpec, TensorSpec,
};
use vinecs_train::loaded_run::LoadedRun;
use vinecs_train::model::Skinning;

use crate::graph_names::{GraphNames, name_graph};

pub const SKIN_NET_FILE: &str = "skin_net.onnx";
pub const SKIN_NET_POINTS_FILE: &str = "skin_net_points.onnx";
pub const ALBEDO_NET_FILE: &str = "albedo_net.onnx";
pub const SHADOW_NET_FILE: &str = "shadow_net.onnx";
pub const MOTION_OFFSET_NET_POINTS_FILE: &str = "motion_offset_net_points.onnx";
pub const MOTION_OFFSET_NET_FILE: &str = "motion_offset_net.onnx";
pub const TEMPLATE_FILE: &str = "template.ply";
pub const INITIAL_WEIGHTS_FILE: &str = "initial_weights.npy";
pub const FIXED_WEIGHTS_FILE: &str = "weights.npy";
/// The symbol of the dynamic point axis in every graph.
pub const POINTS_AXIS: &str = "points";

/// What an export wrote.
pub struct ExportSummary {
    pub dir: PathBuf,
    pub files: Vec<String>,
}

fn spec(name: &str, shape: Vec<Dimension>, description: &str) -> TensorSpec {
    TensorSpec { name: name.into(), shape, dtype: "float32".into(), description: description.into() }
}

fn points() -> Dimension {
    Dimension::Dynamic(POINTS_AXIS.into())
}

fn encoding_spec(encoding: &PositionalEncoding) -> EncodingSpec {
    EncodingSpec { centre: encoding.centre, half_extent: encoding.half_extent, frequencies: encoding.frequencies }
}

/// Two point counts for the exporter's paired traces: distinct odd numbers that equal no
/// static size of the graph, so only the point axis differs between the traces.
fn trace_sizes(static_sizes: &[usize]) -> (usize, usize) {
    let mut free = (7..).step_by(2).filter(|n| !static_sizes.contains(n));
    (free.next().expect("infinite"), free.next().expect("infinite"))
}

fn dynamic_rows() -> InputSpec {
    InputSpec::new([AxisSpec::dynamic(POINTS_AXIS), AxisSpec::Static])
}

fn write_graph(dir: &Path, file: &str, bytes: Vec<u8>, names: &GraphNames) -> anyhow::Result<()> {
    let named = name_graph(&bytes, names).with_context(|| format!("{file}: naming the exported graph"))?;
    let path = dir.join(file);
    std::fs::write(&path, named).with_context(|| format!("{}: cannot write", path.display()))
}

/// `point_features [P, H]`: a point graph's output, and its per-pose graph's first input.
fn point_features_spec(h: usize, description: &str) -> TensorSpec {
    spec("point_features", vec![points(), Dimension::Fixed(h)], description)
}

/// The part of a network that sees the points alone as a graph of its own, `encoded_points [P,
/// E]` -> `point_features [P, H]`: it depends on no pose, so a runtime runs it once per point set.
struct PointGraph<'a> {
    file: &'a str,
    /// The graph in an error message.
    what: &'a str,
    /// The meaning of its output.
    features: &'a str,
    doc: &'a str,
}

impl PointGraph<'_> {
    /// Writes the graph of `forward` (`h` features a point) of `module` on points encoded by
    /// `encoding`, traced at the two point counts `sizes`, into `dir`.
    #[allow(clippy::too_many_arguments)]
    fn export<M: Module>(
        &self,
        module: &M,
        forward: fn(&M, Tensor<2>) -> Tensor<2>,
        h: usize,
        encoding: &PositionalEncoding,
        sizes: (usize, usize),
        device: &Device,
        dir: &Path,
    ) -> anyhow::Result<GraphSpec> {
        let e = encoding.dims();
        let encoded = |n: usize| Tensor::<2>::zeros([n, e], device);
        let model = OnnxExporter::new()
            .export_dynamic(module, encoded(sizes.0), encoded(sizes.1), &[dynamic_rows()], forward)
            .map_err(|error| anyhow::anyhow!("{} cannot be exported: {error}", self.what))?;
        let inputs = vec![spec(
            "encoded_points",
            vec![points(), Dimension::Fixed(e)],
            "positional encoding of canonical points (see encoding)",
        )];
        let outputs = vec![point_features_spec(h, self.features)];
        write_graph(dir, self.file, model.into_bytes(), &graph_names(&inputs, &outputs, self.doc))?;
        Ok(GraphSpec { file: self.file.into(), encoding: encoding_spec(encoding), inputs, outputs })
    }
}

/// SkinNet as two graphs. `skin_net_points.onnx`: `encoded_points [P, E]` -> `point_features
/// [P, H]`, the point half of the first layer, which does not depend on the pose (run once per
/// point set). `skin_net.onnx`, per pose: `point_features [P, H]`, `pose [1, 3J]`,
/// `prior_logits [P, J]` -> `weights [P, J]`. Returns the two specs in that order.
pub fn export_skin_net(
    net: &SkinNet,
    encoding: &PositionalEncoding,
    joints: usize,
    device: &Device,
    dir: &Path,
) -> anyhow::Result<(GraphSpec, GraphSpec)> {
    let e = encoding.dims();
    let h = net.point_layer().weight.dims()[1];
    let (a, b) = trace_sizes(&[e, h, 3 * joints, joints]);
    let features = "SkinNet's first layer on the encoded points without the pose: the output of skin_net_points";
    let feature_spec = || point_features_spec(h, features);
    let point_graph = PointGraph {
        file: SKIN_NET_POINTS_FILE,
        what: "SkinNet's point features",
        features,
        doc: "VINECS SkinNet, point features (Sec. 3.2)",
    }
    .export(net.point_layer(), |layer: &Linear, p| layer.forward(p), h, encoding, (a, b), device, dir)?;

    let inputs = |n: usize| {
        (
            Tensor::<2>::zeros([n, h], device),
            Tensor::<2>::zeros([1, 3 * joints], device),
            Tensor::<2>::zeros([n, joints], device),
        )
    };
    let specs = [dynamic_rows(), InputSpec::new([AxisSpec::Static, AxisSpec::Static]), dynamic_rows()];
    let model = OnnxExporter::new()
        .export_dynamic(&net.pose_half(), inputs(a), inputs(b), &specs, |half, (f, q, r)| half.forward(f, q, r))
        .map_err(|e| anyhow::anyhow!("SkinNet cannot be exported: {e}"))?;
    let inputs = vec![
        feature_spec(),
        spec("pose", vec![Dimension::Fixed(1), Dimension::Fixed(3 * joints)], "normalised pose (see normalized_pose)"),
        spec(
            "prior_logits",
            vec![points(), Dimension::Fixed(joints)],
            "log(W_0 + prior_epsilon) of the initial weights W_0 at the points",
        ),
    ];
    let outputs = vec![spec("weights", vec![points(), Dimension::Fixed(joints)], "skinning weights, rows sum to 1")];
    write_graph(dir, SKIN_NET_FILE, model.into_bytes(), &graph_names(&inputs, &outputs, "VINECS SkinNet (Sec. 3.2)"))?;
    let graph = GraphSpec { file: SKIN_NET_FILE.into(), encoding: encoding_spec(encoding), inputs, outputs };
    Ok((point_graph, graph))
}

/// AlbedoNet: `encoded_points [P, E]` -> `albedo [P, 3]`.
pub fn export_albedo_net(
    net: &AlbedoNet,
    encoding: &PositionalEncoding,
    device: &Device,
    dir: &Path,
) -> anyhow::Result<GraphSpec> {
    let e = encoding.dims();
    let (a, b) = trace_sizes(&[e, 3]);
    let input = |n: usize| Tensor::<2>::zeros([n, e], device);
    let model = OnnxExporter::new()
        .export_dynamic(net, input(a), input(b), &[dynamic_rows()], |net, p| net.forward(p))
        .map_err(|e| anyhow::anyhow!("AlbedoNet cannot be exported: {e}"))?;
    let inputs =
        vec![spec("encoded_points", vec![points(), Dimension::Fixed(e)], "positional encoding of canonical points")];
    let outputs =
        vec![spec("albedo", vec![points(), Dimension::Fixed(3)], "RGB in [0, 1], the capture images' colour space")];
    write_graph(
        dir,
        ALBEDO_NET_FILE,
        model.into_bytes(),
        &graph_names(&inputs, &outputs, "VINECS AlbedoNet (Sec. 3.3)"),
    )?;
    Ok(GraphSpec { file: ALBEDO_NET_FILE.into(), encoding: encoding_spec(encoding), inputs, outputs })
}

/// ShadowNet: `encoded_points [P, E]`, `poses [P, 3J]`, `normals [P, 3]`, `view_directions
/// [P, 3]` -> `shading [P, 1]`.
pub fn export_shadow_net(
    net: &ShadowNet,
    encoding: &PositionalEncoding,
    joints: usize,
    device: &Device,
    dir: &Path,
) -> anyhow::Result<GraphSpec> {
    let e = encoding.dims();
    let (a, b) = trace_sizes(&[e, 3 * joints, 3, 1]);
    let inputs = |n: usize| {
        (
            Tensor::<2>::zeros([n, e], device),
            Tensor::<2>::zeros([n, 3 * joints], device),
            Tensor::<2>::zeros([n, 3], device),
            Tensor::<2>::zeros([n, 3], device),
        )
    };
    let specs = [dynamic_rows(), dynamic_rows(), dynamic_rows(), dynamic_rows()];
    let model = OnnxExporter::new()
        .export_dynamic(net, inputs(a), inputs(b), &specs, |net, (p, q, n, v)| net.forward_exportable(p, q, n, v))
        .map_err(|e| anyhow::anyhow!("ShadowNet cannot be exported: {e}"))?;
    let inputs = vec![
        spec("encoded_points", vec![points(), Dimension::Fixed(e)], "positional encoding of canonical points"),
        spec("poses", vec![points(), Dimension::Fixed(3 * joints)], "normalised pose of each point's frame"),
        spec("normals", vec![points(), Dimension::Fixed(3)], "unit normals of the posed surface, world space"),
        spec("view_directions", vec![points(), Dimension::Fixed(3)], "unit directions from the camera to the points"),
    ];
    let outputs = vec![spec(
        "shading",
        vec![points(), Dimension::Fixed(1)],
        "positive factor; colour = albedo * shading (Eq. 4)",
    )];
    write_graph(
        dir,
        SHADOW_NET_FILE,
        model.into_bytes(),
        &graph_names(&inputs, &outputs, "VINECS ShadowNet (Sec. 3.3)"),
    )?;
    Ok(GraphSpec { file: SHADOW_NET_FILE.into(), encoding: encoding_spec(encoding), inputs, outputs })
}

/// The motion offsets' network as two graphs, as SkinNet's. `motion_offset_net_points.onnx`:
/// `encoded_points [P, E]` -> `point_features [P, H]` (once per point set).
/// `motion_offset_net.onnx`, per frame: `point_features [P, H]`, `pose [1, 3J]` and `motion
/// [1, M]` with `M = 6J + 8` (the features of `vinecs_kinematics::motion_features`, the scale
/// of the training frames folded into the graph) -> `offsets [P, 3]` (metres). Returns the two
/// specs in that order.
pub fn export_motion_offset_net(
    net: &MotionOffsetNet,
    config: &MotionOffsetNetConfig,
    device: &Device,
    dir: &Path,
) -> anyhow::Result<(GraphSpec, GraphSpec)> {
    let encoding = &config.encoding;
    let (e, m, p) = (encoding.dims(), config.motion_dims(), config.pose_dims);
    let point_half = net.point_half();
    let h = point_half.width();
    let (a, b) = trace_sizes(&[e, h, m, p, 3]);
    let features = match config.basis_rank {
        0 => "the motion offsets' first layer on the encoded points: the output of motion_offset_net_points",
        _ => {
            "the motion offsets' basis, column a K + k axis a's k-th basis offset: the output of motion_offset_net_points"
        }
    };
    let feature_spec = || point_features_spec(h, features);
    let point_graph = PointGraph {
        file: MOTION_OFFSET_NET_POINTS_FILE,
        what: "the motion offsets' point features",
        features,
        doc: "VINECS motion offsets, point features",
    }
    .export(&point_half, MotionOffsetPointHalf::forward, h, encoding, (a, b), device, dir)?;

    let half = net.frame_half(config);
    let inputs = |n: usize| {
        (Tensor::<2>::zeros([n, h], device), Tensor::<2>::zeros([1, p], device), Tensor::<2>::zeros([1, m], device))
    };
    let fixed = || InputSpec::new([AxisSpec::Static, AxisSpec::Static]);
    let specs = [dynamic_rows(), fixed(), fixed()];
    let model = OnnxExporter::new()
        .export_dynamic(&half, inputs(a), inputs(b), &specs, |half, (f, q, x)| half.forward(f, q, x))
        .map_err(|e| anyhow::anyhow!("the motion offsets' network cannot be exported: {e}"))?;
    let inputs = vec![
        feature_spec(),
        spec(
            "pose",
            vec![Dimension::Fixed(1), Dimension::Fixed(p)],
            "normalised pose of the frame (see normalized_pose)",
        ),
        spec(
            "motion",
            vec![Dimension::Fixed(1), Dimension::Fixed(m)],
            "motion features of the frame (see motion_offsets.motion_features)",
        ),
    ];
    let outputs = vec![spec(
        "offsets",
        vec![points(), Dimension::Fixed(3)],
        "offset of each point in metres, in the frame motion_offsets.space names",
    )];
    write_graph(
        dir,
        MOTION_OFFSET_NET_FILE,
        model.into_bytes(),
        &graph_names(&inputs, &outputs, "VINECS motion offsets"),
    )?;
    let graph = GraphSpec { file: MOTION_OFFSET_NET_FILE.into(), encoding: encoding_spec(encoding), inputs, outputs };
    Ok((point_graph, graph))
}

/// The manifest's description of the motion offsets' motion input for `joints` joints.
pub fn motion_features_spec(joints: usize) -> MotionFeaturesSpec {
    MotionFeaturesSpec {
        length: vinecs_kinematics::motion_feature_count(joints),
        layout: "[velocity of the normalised pose n_t - n_(t-1) (3J), its acceleration n_t - 2 n_(t-1) + n_(t-2) (3J), the root's velocity H_t^-1 (p_t - p_(t-1)) (3), its acceleration H_t^-1 (p_t - 2 p_(t-1) + p_(t-2)) (3), the heading's rate of turn about `up` and its change (2)]: n the normalised pose, p the root translation (metres), H_t the root's heading (its twist about `up`) at frame t; per frame, radians and metres".into(),
        window: "frame t and the two frames before it in the motion's order; a motion's first frames repeat its first ([p0, p0, p0], [p1, p0, p0], [p2, p1, p0], ...); a still pose gives zeros".into(),
    }
}

fn graph_names(inputs: &[TensorSpec], outputs: &[TensorSpec], doc: &str) -> GraphNames {
    GraphNames::from_specs(inputs, outputs, doc)
}

/// The template's colours from AlbedoNet, `[N]` RGB in `[0, 1]` (the images' sRGB).
pub fn albedo_colours(run: &LoadedRun) -> Vec<glam::Vec3> {
    let positions: Vec<[f32; 3]> = run.character.template.positions.iter().map(|p| p.to_array()).collect();
    let encoded = run.model.spec.albedo_net.encoding.encode(&positions, &run.device);
    let albedo = run.model.albedo.forward(encoded);
    albedo
        .into_data()
        .try_into_vec::<f32>()
        .expect("f32 tensor")
        .chunks(3)
        .map(|c| glam::Vec3::new(c[0], c[1], c[2]))
        .collect()
}

/// The capture's skeleton in the manifest's form.
pub fn skeleton_entries(capture: &Capture) -> Vec<JointEntry> {
    capture
        .skeleton
        .joints
        .iter()
        .map(|j| JointEntry {
            name: j.name.clone(),
            parent: j.parent.map_or(-1, |p| p as i64),
            offset: j.offset.to_array(),
            rotation: j.rest_rotation.to_array(),
        })
        .collect()
}

/// Writes the export of `run` (trained on `capture`) into `dir`, which is created.
pub fn export_run(run: &LoadedRun, capture: &Capture, target: &Path) -> anyhow::Result<ExportSummary> {
    if let Skinning::Displacement(_) = &run.model.skinning {
        anyhow::bail!(
            "{}: a `displacement` run poses displaced vertices, which this export format (weights for linear blend skinning) cannot hold; export a full, no-rend, albedo-only or static run",
            run.dir.display()
        );
    }
    // Checked before any work; the files go into a sibling folder, moved into place when all
    // are written. An earlier export (its character.json) is replaced whole.
    let own = |d: &Path| d.join(vinecs_runtime::manifest::MANIFEST_FILE).is_file();
    let existing = Existing::Replace { what: "an earlier export (character.json)", is_own: &own };
    let staged = StagedDir::begin(target, "--out", existing)?;
    let dir = staged.path();
    let spec = &run.model.spec;
    let joints = spec.joints;
    let mut files = Vec::new();
    let skinning = match &run.model.skinning {
        Skinning::Net(net) => {
            let (point_graph, graph) = export_skin_net(net, &spec.skin_net.encoding, joints, &run.device, dir)?;
            files.extend([SKIN_NET_POINTS_FILE.to_string(), SKIN_NET_FILE.to_string()]);
            SkinningSpec::SkinNet { point_graph, graph, prior_epsilon: PRIOR_EPSILON }
        }
        Skinning::Static(weights) => {
            let values = weights.forward(1).into_data().try_into_vec::<f32>().expect("f32 tensor");
            let path = dir.join(FIXED_WEIGHTS_FILE);
            write_weights(&path, &values, joints)?;
            files.push(FIXED_WEIGHTS_FILE.to_string());
            SkinningSpec::FixedWeights { file: FIXED_WEIGHTS_FILE.into() }
        }
        Skinning::Displacement(_) => unreachable!("refused above, before the directory was created"),
    };
    let albedo_net = export_albedo_net(&run.model.albedo, &spec.albedo_net.encoding, &run.device, dir)?;
    files.push(ALBEDO_NET_FILE.to_string());
    let shadow_net = match &run.model.shadow {
        Some(net) => {
            files.push(SHADOW_NET_FILE.to_string());
            Some(export_shadow_net(net, &spec.shadow_net.encoding, joints, &run.device, dir)?)
        }
        None => None,
    };
    let motion_offsets = match (&run.model.motion_offsets, &spec.motion_offset_net) {
        (Some(net), Some(config)) => {
            let (point_graph, graph) = export_motion_offset_net(net, config, &run.device, dir)?;
            files.extend([MOTION_OFFSET_NET_POINTS_FILE.to_string(), MOTION_OFFSET_NET_FILE.to_string()]);
            let space = match config.space {
                OffsetSpace::Canonical => manifest::OffsetSpace::Canonical,
                OffsetSpace::Posed => manifest::OffsetSpace::Posed,
            };
            let motion_features = motion_features_spec(joints);
            Some(MotionOffsetsSpec {
                point_graph,
                graph,
                space,
                motion_features,
                zero_when_still: config.zero_when_still,
            })
        }
        _ => None,
    };
    let mut template = run.character.template.clone();
    template.colors = Some(albedo_colours(run));
    template.compute_normals();
    let template_path = dir.join(TEMPLATE_FILE);
    vinecs::mesh_io::write_ply(&template_path, &template)
        .with_context(|| format!("{}: cannot write", template_path.display()))?;
    write_weights(&dir.join(INITIAL_WEIGHTS_FILE), &run.character.weights, joints)?;
    files.extend([TEMPLATE_FILE.to_string(), INITIAL_WEIGHTS_FILE.to_string()]);
    let canonical = capture.canonical_pose();
    let manifest = Manifest {
        format: FORMAT.into(),
        version: FORMAT_VERSION,
        subject: capture.subject.name.clone(),
        units: "meters".into(),
        up: capture.subject.up.to_array(),
        skeleton: skeleton_entries(capture),
        canonical_pose: PoseEntry {
            root_translation: canonical.root_translation.to_array(),
            rotations: canonical.rotations.iter().map(|r| r.to_array()).collect(),
        },
        normalized_pose: NormalizedPoseSpec {
            length: 3 * joints,
            layout: "[alpha' (3), rho_1 (3), ..., rho_(J-1) (3)]: the root's axis-angle rotation without its twist about `up`, then every other joint's local axis-angle rotation (radians), skeleton order".into(),
            removed: "the root translation, and the root rotation's twist about `up` (swing-twist decomposition of rest * R(alpha) * rest^-1 in the world frame); zero at the rest pose".into(),
        },
        template: TemplateSpec {
            file: TEMPLATE_FILE.into(),
            vertices: template.vertex_count(),
            faces: template.faces.len(),
            initial_weights: INITIAL_WEIGHTS_FILE.into(),
        },
        skinning,
        albedo_net,
        shadow_net,
        motion_offsets,
    };
    manifest.write(dir)?;
    files.push(vinecs_runtime::manifest::MANIFEST_FILE.to_string());
    Ok(ExportSummary { dir: staged.commit()?, files })
}
