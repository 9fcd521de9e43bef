//! A character exported by `export --format onnx`, opened once and posed for any skeletal
//! pose: SkinNet through tract, then linear blend skinning (Eq. 1-3 of the paper); with motion
//! offsets, each frame of a motion after the two before it.

use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use glam::Vec3;

use crate::encoding::encode;
use crate::error::RuntimeError;
use crate::graph::{Graph, GraphState};
use crate::manifest::{GraphSpec, Manifest, OffsetSpace, SkinningSpec};
use crate::ply::{Mesh, read_ply};
use crate::skeleton::{Pose, Skeleton, linear_blend_skinning};

/// How weights are computed for a pose.
enum Skinning {
    /// SkinNet on the template's point features, with the prior logits `[N, J]`, which do not
    /// depend on the pose.
    Net {
        graph: BlockedGraph,
        prior: Vec<f32>,
    },
    Fixed(Vec<f32>),
}

/// The motion offsets' network on the template's point features, and where its offsets apply.
struct MotionOffsets {
    graph: BlockedGraph,
    space: OffsetSpace,
    zero_when_still: bool,
}

/// A per-pose graph over the template's vertices. Its first input, the points' features,
/// depends on no pose: the export's point graph computes it once, at open. It runs in blocks
/// of vertices, one contiguous share of blocks per thread.
struct BlockedGraph {
    shares: Vec<Vec<Block>>,
    features: Vec<f32>,
    feature_dims: usize,
    /// Values per vertex of the graph's output.
    output_dims: usize,
}

/// A graph over the vertices `start .. start + len`, typed for `len` points, with the state its
/// runs reuse (one thread runs a block at a time, so its lock is never contended).
struct Block {
    start: usize,
    len: usize,
    graph: Arc<Graph>,
    state: Mutex<GraphState>,
}

/// Most vertices per SkinNet run: small enough for a block's activations (`len x hidden`
/// floats) to stay in a core's cache, large enough for tract's matmul kernels to run at full
/// width (256 to 4096 measured slower on CesiumMan and on 10 000 vertices).
const BLOCK_VERTICES: usize = 1024;

/// `(start, len)` blocks covering `n` vertices in `shares` contiguous runs of nearly equal
/// length (one per thread, so that none waits for another; no more runs than a full block
/// each would need), each cut into nearly equal blocks of at most [`BLOCK_VERTICES`].
fn block_ranges(n: usize, shares: usize) -> Vec<Vec<(usize, usize)>> {
    let shares = shares.clamp(1, n.div_ceil(BLOCK_VERTICES).max(1));
    let even = |start: usize, len: usize, parts: usize| -> Vec<(usize, usize)> {
        (0..parts).map(|k| (start + len * k / parts, len * (k + 1) / parts - len * k / parts)).collect()
    };
    even(0, n, shares)
        .into_iter()
        .filter(|&(_, len)| len > 0)
        .map(|(start, len)| even(start, len, len.div_ceil(BLOCK_VERTICES)))
        .collect()
}

impl BlockedGraph {
    /// Loads `point_graph` and `graph` (files in `dir`) for the blocks of `encoded`'s `n` points
    /// (`[n, E]`) on at most `threads` threads and computes the point features; `more_inputs(len)`
    /// are the shapes of `graph`'s inputs after the features for a block of `len` points, whose
    /// output is `[len, output_dims]`.
    fn open(
        dir: &Path,
        point_graph: &GraphSpec,
        graph: &GraphSpec,
        encoded: &[f32],
        threads: usize,
        more_inputs: impl Fn(usize) -> Vec<Vec<usize>>,
        output_dims: usize,
    ) -> Result<BlockedGraph, RuntimeError> {
        let e = point_graph.encoding.dims();
        let n = encoded.len() / e;
        let h = point_graph.output_columns().expect("Manifest::read checks a point graph's output shape");
        let (point_path, path) = (dir.join(&point_graph.file), dir.join(&graph.file));
        // Both graphs typed for each block length (at most two), the point features computed
        // here once, block by block.
        let mut typed: Vec<(usize, Graph, Arc<Graph>)> = Vec::new();
        // Allocated once the point graph is known to give `h` features a point.
        let mut features = Vec::new();
        let mut shares = Vec::new();
        for ranges in block_ranges(n, threads) {
            let mut blocks = Vec::new();
            for (start, len) in ranges {
                if !typed.iter().any(|t| t.0 == len) {
                    let points = Graph::load(&point_path, &[vec![len, e]], &[len, h])?;
                    let shapes: Vec<Vec<usize>> = std::iter::once(vec![len, h]).chain(more_inputs(len)).collect();
                    typed.push((len, points, Arc::new(Graph::load(&path, &shapes, &[len, output_dims])?)));
                }
                let (_, points, graph) = typed.iter().find(|t| t.0 == len).expect("typed above");
                if features.is_empty() {
                    features = vec![0.0f32; n * h];
                }
                let block = points.run(&[(&encoded[start * e..(start + len) * e], &[len, e])])?;
                if block.len() != len * h {
                    return Err(RuntimeError::file(
                        &point_path,
                        format!("{} values for {len} points; character.json says {h} features a point", block.len()),
                    ));
                }
                features[start * h..(start + len) * h].copy_from_slice(&block);
                blocks.push(Block { start, len, graph: graph.clone(), state: Mutex::new(graph.state()?) });
            }
            shares.push(blocks);
        }
        Ok(BlockedGraph { shares, features, feature_dims: h, output_dims })
    }

    /// The graph's output `[N, output_dims]` over every block, the first share on the calling
    /// thread and the others on threads of their own; `more_inputs(start, len)` gives a block's
    /// inputs after its features. `what` names an output value in the error a non-finite one
    /// (damaged parameters) gives.
    fn run<'a>(
        &self,
        more_inputs: impl Fn(usize, usize) -> Vec<(&'a [f32], Vec<usize>)> + Sync,
        what: &str,
    ) -> Result<Vec<f32>, RuntimeError> {
        let (h, c) = (self.feature_dims, self.output_dims);
        let run = |block: &Block, out: &mut [f32]| -> Result<(), RuntimeError> {
            let (start, len) = (block.start, block.len);
            let features = &self.features[start * h..(start + len) * h];
            let more = more_inputs(start, len);
            let feature_shape = [len, h];
            let inputs: Vec<(&[f32], &[usize])> = std::iter::once((features, &feature_shape[..]))
                .chain(more.iter().map(|(values, shape)| (*values, shape.as_slice())))
                .collect();
            let mut state = block.state.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
            let values = block.graph.run_in(&mut state, &inputs)?;
            // Finite but huge parameters (a damaged graph) give NaN or infinite values.
            if let Some(i) = values.iter().position(|w| !w.is_finite()) {
                return Err(RuntimeError::file(
                    block.graph.path(),
                    format!(
                        "{what} {} of vertex {} is {}: the graph's parameters are damaged",
                        i % c,
                        start + i / c,
                        values[i]
                    ),
                ));
            }
            out.copy_from_slice(&values);
            Ok(())
        };
        let n = self.features.len() / h;
        let mut output = vec![0.0f32; n * c];
        // Each block's rows of the output; blocks are contiguous and in order.
        let mut work: Vec<Vec<(&Block, &mut [f32])>> = Vec::new();
        let mut rest = output.as_mut_slice();
        for share in &self.shares {
            let mut outputs = Vec::new();
            for block in share {
                let (out, tail) = std::mem::take(&mut rest).split_at_mut(block.len * c);
                outputs.push((block, out));
                rest = tail;
            }
            work.push(outputs);
        }
        let run_all = |share: Vec<(&Block, &mut [f32])>| share.into_iter().try_for_each(|(b, out)| run(b, out));
        let mut shares = work.into_iter();
        let first = shares.next().expect("at least one share");
        std::thread::scope(|scope| {
            let handles: Vec<_> = shares.map(|share| scope.spawn(|| run_all(share))).collect();
            let here = run_all(first);
            handles
                .into_iter()
                .try_for_each(|h| h.join().unwrap_or_else(|panic| std::panic::resume_unwind(panic)))
                .and(here)
        })?;
        Ok(output)
    }

    fn threads(&self) -> usize {
        self.shares.len()
    }
}

pub struct Character {
    dir: PathBuf,
    pub manifest: Manifest,
    skeleton: Skeleton,
    canonical: Pose,
    up: Vec3,
    /// The canonical template (with AlbedoNet's colours).
    pub template: Mesh,
    template_points: Vec<Vec3>,
    skinning: Skinning,
    motion_offsets: Option<MotionOffsets>,
}

/// The .npy preamble checked before `npyz` reads it, which allocates what the header length
/// claims (as `vinecs_datasets::weights_file::open_npy` does; this crate depends on none
/// of ours).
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

fn read_weights(path: &Path, shape: [usize; 2]) -> Result<Vec<f32>, RuntimeError> {
    let bytes = std::fs::read(path).map_err(|e| RuntimeError::file(path, format!("cannot read: {e}")))?;
    check_npy_preamble(&bytes).map_err(|e| RuntimeError::file(path, e))?;
    let file = npyz::NpyFile::new(&bytes[..]).map_err(|e| RuntimeError::file(path, format!("not a .npy file: {e}")))?;
    let expected = [shape[0] as u64, shape[1] as u64];
    if file.shape() != expected {
        return Err(RuntimeError::file(path, format!("expected shape {expected:?}, found {:?}", file.shape())));
    }
    let values: Vec<f32> =
        file.into_vec().map_err(|e| RuntimeError::file(path, format!("expected float32 values: {e}")))?;
    if let Some(i) = values.iter().position(|w| !w.is_finite() || *w < 0.0) {
        return Err(RuntimeError::file(path, format!("entry {i} ({}) is not a finite non-negative weight", values[i])));
    }
    Ok(values)
}

impl Character {
    /// Opens an export directory: reads and checks `character.json`, the template and the
    /// weights, and loads SkinNet into tract for the template's vertex count, to run on as
    /// many threads as the machine has.
    pub fn open(dir: &Path) -> Result<Character, RuntimeError> {
        let threads = std::thread::available_parallelism().map_or(1, |t| t.get());
        Character::open_with_threads(dir, threads)
    }

    /// [`Character::open`] with SkinNet split over at most `threads` threads (1: the calling
    /// thread only).
    pub fn open_with_threads(dir: &Path, threads: usize) -> Result<Character, RuntimeError> {
        let manifest = Manifest::read(dir)?;
        let j = manifest.joint_count();
        let skeleton = Skeleton::new(&manifest.skeleton);
        let canonical = Pose::from_entry(&manifest.canonical_pose, j, "character.json: canonical_pose")?;
        let template_path = dir.join(&manifest.template.file);
        let template = read_ply(&template_path)?;
        let n = template.positions.len();
        if n != manifest.template.vertices || template.faces.len() != manifest.template.faces {
            return Err(RuntimeError::file(
                &template_path,
                format!(
                    "{n} vertices and {} faces, but character.json says {} and {}",
                    template.faces.len(),
                    manifest.template.vertices,
                    manifest.template.faces
                ),
            ));
        }
        let skinning = match &manifest.skinning {
            SkinningSpec::SkinNet { point_graph, graph, prior_epsilon } => {
                let initial = read_weights(&dir.join(&manifest.template.initial_weights), [n, j])?;
                let encoded = encode(&point_graph.encoding, &template.positions);
                let shapes = |len| vec![vec![1, 3 * j], vec![len, j]];
                let graph = BlockedGraph::open(dir, point_graph, graph, &encoded, threads, shapes, j)?;
                Skinning::Net { graph, prior: initial.iter().map(|w| (w + prior_epsilon).ln()).collect() }
            }
            SkinningSpec::FixedWeights { file } => Skinning::Fixed(read_weights(&dir.join(file), [n, j])?),
        };
        let motion_offsets = match &manifest.motion_offsets {
            Some(spec) => {
                let encoded = encode(&spec.point_graph.encoding, &template.positions);
                let m = spec.motion_features.length;
                let shapes = |_| vec![vec![1, 3 * j], vec![1, m]];
                let graph = BlockedGraph::open(dir, &spec.point_graph, &spec.graph, &encoded, threads, shapes, 3)?;
                Some(MotionOffsets { graph, space: spec.space, zero_when_still: spec.zero_when_still })
            }
            None => None,
        };
        let template_points = template.positions.iter().map(|p| Vec3::from(*p)).collect();
        let up = Vec3::from(manifest.up);
        Ok(Character {
            dir: dir.to_path_buf(),
            manifest,
            skeleton,
            canonical,
            up,
            template,
            template_points,
            skinning,
            motion_offsets,
        })
    }

    pub fn dir(&self) -> &Path {
        &self.dir
    }

    pub fn joint_count(&self) -> usize {
        self.skeleton.len()
    }

    pub fn vertex_count(&self) -> usize {
        self.template_points.len()
    }

    /// Joint names in skeleton order (the order of a pose's rotations).
    pub fn joint_names(&self) -> impl Iterator<Item = &str> {
        self.manifest.skeleton.iter().map(|j| j.name.as_str())
    }

    /// A pose checked against this character's skeleton.
    pub fn checked_pose(&self, rotations: &[[f32; 3]], root_translation: [f32; 3]) -> Result<Pose, RuntimeError> {
        Pose::new(rotations, root_translation, self.joint_count(), "pose")
    }

    /// The skinning weights of the template's vertices in `pose`, row-major `[N, J]`.
    pub fn weights(&self, pose: &Pose) -> Result<Vec<f32>, RuntimeError> {
        match &self.skinning {
            Skinning::Fixed(weights) => Ok(weights.clone()),
            Skinning::Net { graph, prior } => {
                let j = self.joint_count();
                let normalized = self.skeleton.normalized_pose(pose, self.up);
                let inputs = |start: usize, len: usize| {
                    vec![(&normalized[..], vec![1, 3 * j]), (&prior[start * j..(start + len) * j], vec![len, j])]
                };
                graph.run(inputs, "weight")
            }
        }
    }

    /// Whether the export has motion offsets (a run trained with `--motion-offsets`).
    pub fn has_motion_offsets(&self) -> bool {
        self.motion_offsets.is_some()
    }

    /// The motion offsets of the template's vertices at frame `window[0]` of a motion whose two
    /// frames before it are `window[1]` and `window[2]` (a clip's first frames repeat its
    /// first), in metres: canonical, or in the root's posed frame (`character.json`'s
    /// `motion_offsets.space`); `None` for an export without them. A still motion skips the
    /// graph when the export says its offsets are zero then (`zero_when_still`).
    pub fn motion_offsets(&self, window: [&Pose; 3]) -> Result<Option<Vec<Vec3>>, RuntimeError> {
        let Some(offsets) = &self.motion_offsets else { return Ok(None) };
        let j = self.joint_count();
        let normalized = self.skeleton.normalized_pose(window[0], self.up);
        let motion = self.skeleton.motion_features(window, self.up);
        if offsets.zero_when_still && motion.iter().all(|&m| m == 0.0) {
            return Ok(Some(vec![Vec3::ZERO; self.vertex_count()]));
        }
        let inputs = |_, _| vec![(&normalized[..], vec![1, 3 * j]), (&motion[..], vec![1, motion.len()])];
        let values = offsets.graph.run(inputs, "offset coordinate")?;
        Ok(Some(values.chunks_exact(3).map(|o| Vec3::new(o[0], o[1], o[2])).collect()))
    }

    /// The template's vertices at frame `window[0]` of a motion (world space, the capture's
    /// units), `window[1]` and `window[2]` the two frames before it, which a character with
    /// motion offsets follows (a clip's first frames repeat its first: `[p0, p0, p0]`,
    /// `[p1, p0, p0]`, then `[p2, p1, p0]`, ...).
    pub fn pose_in_motion(&self, window: [&Pose; 3]) -> Result<Vec<[f32; 3]>, RuntimeError> {
        let pose = window[0];
        let weights = self.weights(pose)?;
        let transforms = self.skeleton.skinning_transforms(&self.canonical, pose);
        let offsets = self.motion_offsets(window)?;
        let space = self.motion_offsets.as_ref().map(|m| m.space);
        let posed = match (&offsets, space) {
            (Some(offsets), Some(OffsetSpace::Canonical)) => {
                let displaced: Vec<Vec3> = self.template_points.iter().zip(offsets).map(|(x, o)| *x + *o).collect();
                linear_blend_skinning(&displaced, &weights, &transforms)
            }
            (Some(offsets), Some(OffsetSpace::Posed)) => {
                let root = transforms[0].matrix3;
                let skinned = linear_blend_skinning(&self.template_points, &weights, &transforms);
                skinned.into_iter().zip(offsets).map(|(v, o)| v + root * *o).collect()
            }
            _ => linear_blend_skinning(&self.template_points, &weights, &transforms),
        };
        Ok(posed.into_iter().map(|v| v.to_array()).collect())
    }

    /// The template's vertices in `pose` as a still frame (world space, the capture's units):
    /// [`Character::pose_in_motion`] of a motion at rest in `pose`. To follow a motion, pose
    /// its frames with `pose_in_motion` ([`crate::animate`] does).
    pub fn pose(&self, pose: &Pose) -> Result<Vec<[f32; 3]>, RuntimeError> {
        self.pose_in_motion([pose, pose, pose])
    }

    /// How many threads SkinNet runs on.
    pub fn threads(&self) -> usize {
        match &self.skinning {
            Skinning::Net { graph, .. } => graph.threads(),
            Skinning::Fixed(_) => 1,
        }
    }

    /// [`Character::pose`] from plain arrays: one axis-angle rotation per joint (skeleton
    /// order, radians) and the root translation.
    pub fn pose_from(&self, rotations: &[[f32; 3]], root_translation: [f32; 3]) -> Result<Vec<[f32; 3]>, RuntimeError> {
        self.pose(&self.checked_pose(rotations, root_translation)?)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn blocks_cover_every_vertex_once_in_even_shares() {
        for n in [1, 2, 1023, 1024, 1025, 2338, 9800] {
            for threads in [1, 2, 3, 16] {
                let shares = block_ranges(n, threads);
                assert_eq!(shares.len(), threads.min(n.div_ceil(BLOCK_VERTICES)), "{n}, {threads}: {shares:?}");
                let lengths: Vec<usize> = shares.iter().map(|s| s.iter().map(|b| b.1).sum()).collect();
                assert!(
                    lengths.iter().max().unwrap() - lengths.iter().min().unwrap() <= 1,
                    "{n}, {threads}: {lengths:?}"
                );
                let mut next = 0;
                for (start, len) in shares.iter().flatten() {
                    assert_eq!(*start, next, "{n}, {threads}: {shares:?}");
                    assert!(*len > 0 && *len <= BLOCK_VERTICES, "{n}, {threads}: {shares:?}");
                    next += len;
                }
                assert_eq!(next, n);
            }
        }
        assert_eq!(block_ranges(2338, 1), vec![vec![(0, 779), (779, 779), (1558, 780)]]);
        assert_eq!(block_ranges(9800, 2)[0].len(), 5);
    }
}
