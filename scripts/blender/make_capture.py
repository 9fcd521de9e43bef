"""Renders a rigged character with Blender (Cycles) into a capture of the dataset format.

usage:
  blender -b --factory-startup -t 1 --python scripts/blender/make_capture.py -- --out DIR \
      [--character CesiumMan.gltf|procedural] [--views 12] [--res 256] [--train-frames 160] \
      [--test-frames 60] [--motion random|motion.json] [--twists] [--skinning lbs|preserve-volume] \
      [--garment none|skirt] [--samples 32] [--seed 1] [--quick]

The capture follows docs/DATASET.md: subject.json, cameras.json (OpenCV convention), skeleton.json,
motion.json, images/, masks/, parsing/, template/mesh.obj (canonical frame 0, the rest pose) and a
ground-truth surface gt/<frame>.ply for every frame of both splits, in the template's vertex
order. Beside the format it writes template/weights.npy (the character's own skinning weights on
the template's vertices, skeleton order, as make-dataset does), template/labels.npy (the parsing
label of every template vertex) and, last, generator.json (the options and timings; a capture
without it is incomplete).

The skeleton and motion are read back from Blender's evaluated bones in world space (rotations
orthonormalised, the armature's placement folded in), so the project's forward kinematics
reproduce the bones that deformed the surface, whatever frames the importer gave them. With LBS
skinning and no garment, skinning the template with template/weights.npy and those joints gives
the ground truth to float precision; check_capture.py verifies it.
"""

import argparse
import contextlib
import json
import math
import os
import shutil
import struct
import sys
import tempfile
import time
import zlib

import numpy as np

if not hasattr(np, "bool"):
    np.bool = bool  # Debian's Blender 3.4 glTF importer still uses numpy's removed alias

import bpy  # noqa: E402
import mathutils  # noqa: E402

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
DEFAULT_CHARACTER = os.path.join(REPO, "datasets", "assets", "CesiumMan.gltf")
CESIUM_MAN_ATTRIBUTION = (
    '"CesiumMan" by Cesium, from the Khronos Group glTF Sample Models, licensed under CC-BY 4.0'
)

PARSING_LABELS = ["background", "skin", "clothing"]
SKIN, CLOTHING = 1, 2
FIELD_OF_VIEW_DEGREES = 40.0
# Test poses use random amplitudes this much larger than training poses, so they extrapolate.
TEST_RANGE_SCALE = 1.15
# Seconds over which the motion grows from the rest pose (frame 0) to its full amplitude.
RAMP_SECONDS = 0.5
# Test frames over which the amplitude grows from the training to the test range.
TEST_RAMP_FRAMES = 6
# Tolerance (metres) on the joints our forward kinematics give against Blender's bones.
JOINT_TOLERANCE = 1e-5


class CaptureError(Exception):
    """A problem with the inputs or the rig, reported as one line without a traceback."""


# ----------------------------------------------------------------------------------------------
# Options


def parse_args(argv):
    p = argparse.ArgumentParser(
        prog="make_capture.py",
        description="Render a rigged character with Blender into a VINECS capture.",
    )
    p.add_argument("--character", default=DEFAULT_CHARACTER,
                   help="rigged glTF/GLB, or 'procedural' for a figure built here (default: CesiumMan)")
    p.add_argument("--out", required=True, help="output capture folder (must be empty or absent)")
    p.add_argument("--name", help="subject name (default: from the character)")
    p.add_argument("--views", type=int, default=12, help="cameras on a ring at chest height")
    p.add_argument("--res", type=int, default=256, help="square image size in pixels")
    p.add_argument("--train-frames", type=int, default=160, help="training frames, canonical frame 0 included")
    p.add_argument("--test-frames", type=int, default=60, help="test frames, after the training frames")
    p.add_argument("--motion", default="random",
                   help="'random' or a motion.json of the format for the same skeleton (joints map by name)")
    p.add_argument("--motion-skeleton",
                   help="skeleton.json that the --motion file belongs to (default: beside it)")
    p.add_argument("--twists", action="store_true",
                   help="random motion with large twists of the torso and forearms about their bone axes")
    p.add_argument("--skinning", choices=["lbs", "preserve-volume"], default="lbs",
                   help="Blender's armature deformation: linear blend or its volume-preserving (dual quaternion) mode")
    p.add_argument("--garment", choices=["none", "skirt"], default="none",
                   help="a cloth-simulated skirt pinned at the waist")
    p.add_argument("--samples", type=int, default=32, help="Cycles samples per pixel")
    p.add_argument("--bounces", type=int, default=6, help="Cycles light bounces")
    p.add_argument("--seed", type=int, default=1, help="seed of the random motion and of Cycles")
    p.add_argument("--fps", type=float, default=24.0)
    p.add_argument("--background", type=int, nargs=3, default=[128, 128, 128], metavar=("R", "G", "B"),
                   help="grey the subject is composited onto (subject.json background)")
    p.add_argument("--preroll", type=int, default=24,
                   help="frames of rest pose simulated before frame 0, so the garment hangs settled")
    p.add_argument("--quick", action="store_true",
                   help="2 views, 64 px, 3 + 1 frames, 8 samples: a test capture in seconds")
    args = p.parse_args(argv)
    if args.quick:
        args.views, args.res, args.train_frames, args.test_frames, args.samples = 2, 64, 3, 1, 8
        args.preroll = min(args.preroll, 8)
    if args.views < 1 or args.res < 8 or args.train_frames < 1 or args.test_frames < 0 or args.samples < 1:
        raise CaptureError("need at least 1 view, 8 pixels, 1 training frame and 1 sample")
    if args.preroll < 0 or args.fps <= 0:
        raise CaptureError("--preroll must be >= 0 and --fps > 0")
    return args


def script_arguments():
    """The arguments after Blender's `--`."""
    return sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []


# ----------------------------------------------------------------------------------------------
# Rotations (float64 numpy; mathutils works in float32)


def polar_rotation(m):
    """The rotation nearest to `m` and its singular values (the scale it carried)."""
    u, s, vt = np.linalg.svd(m)
    r = u @ vt
    if np.linalg.det(r) < 0:
        raise CaptureError("a bone matrix mirrors space (negative scale); such rigs are not supported")
    return r, s


def quat_from_matrix(m):
    """Unit quaternion [x, y, z, w] with w >= 0 of rotation matrix `m`."""
    t = np.trace(m)
    if t > 0:
        s = 2.0 * math.sqrt(1.0 + t)
        q = [(m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, 0.25 * s]
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        q = [0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s, (m[2, 1] - m[1, 2]) / s]
    elif m[1, 1] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        q = [(m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s, (m[0, 2] - m[2, 0]) / s]
    else:
        s = 2.0 * math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        q = [(m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s, (m[1, 0] - m[0, 1]) / s]
    q = np.array(q)
    q /= np.linalg.norm(q)
    return -q if q[3] < 0 else q


def matrix_from_quat(q):
    x, y, z, w = np.asarray(q, dtype=np.float64) / np.linalg.norm(q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def axis_angle_from_matrix(m):
    q = quat_from_matrix(m)
    s = np.linalg.norm(q[:3])
    if s < 1e-12:
        return 2.0 * q[:3]
    return q[:3] / s * (2.0 * math.atan2(s, q[3]))


def matrix_from_axis_angle(v):
    v = np.asarray(v, dtype=np.float64)
    angle = np.linalg.norm(v)
    if angle < 1e-12:
        return np.eye(3)
    k = v / angle
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(angle) * kx + (1 - math.cos(angle)) * (kx @ kx)


def smoothstep(x):
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def to_numpy(matrix):
    return np.array([list(row) for row in matrix], dtype=np.float64)


def srgb_to_linear(c):
    c = np.asarray(c, dtype=np.float64)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def linear_to_srgb(c):
    c = np.clip(np.asarray(c, dtype=np.float64), 0.0, 1.0)
    return np.where(c <= 0.0031308, c * 12.92, 1.055 * c ** (1 / 2.4) - 0.055)


# ----------------------------------------------------------------------------------------------
# Scene and characters


class Character:
    """A skinned body: its armature object, its mesh object, where it came from and, for glTF,
    the rank of each bone in the file's joint order."""

    def __init__(self, name, armature, body, source, attribution=None, joint_rank=None):
        self.name = name
        self.joint_rank = joint_rank or {}
        self.armature = armature
        self.body = body
        self.source = source
        self.attribution = attribution


def reset_scene(fps):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.render.fps = max(1, round(fps))
    scene.render.fps_base = scene.render.fps / fps
    return scene


def gltf_document(path):
    """The JSON part of a .gltf or .glb file."""
    with open(path, "rb") as f:
        data = f.read()
    if data[:4] == b"glTF":
        length, kind = struct.unpack_from("<I4s", data, 12)
        if kind != b"JSON":
            raise CaptureError(f"{path}: the first GLB chunk is not JSON")
        return json.loads(data[20:20 + length])
    return json.loads(data)


def load_gltf(path):
    if not os.path.isfile(path):
        raise CaptureError(f"{path}: no such character file")
    before = set(bpy.data.objects)
    options = bpy.ops.import_scene.gltf.get_rna_type().properties.keys()
    # glTF splits vertices at UV seams; Blender keeps UVs per corner, so merged vertices lose nothing.
    kwargs = {"merge_vertices": True} if "merge_vertices" in options else {}
    bpy.ops.import_scene.gltf(filepath=path, **kwargs)
    objects = [o for o in bpy.data.objects if o not in before]
    armatures = [o for o in objects if o.type == "ARMATURE"]
    if len(armatures) != 1:
        raise CaptureError(f"{path}: expected one armature, found {len(armatures)}")
    armature = armatures[0]
    skinned = [o for o in objects if o.type == "MESH"
               and any(m.type == "ARMATURE" and m.object == armature for m in o.modifiers)]
    if not skinned:
        raise CaptureError(f"{path}: no mesh is skinned to the armature")
    body = join_meshes(skinned)
    rank = gltf_joint_order(gltf_document(path), armature)
    for o in objects:
        o.animation_data_clear()
        if o.type == "MESH" and o.data.shape_keys:
            o.data.shape_keys.animation_data_clear()
    stem = os.path.splitext(os.path.basename(path))[0]
    attribution = CESIUM_MAN_ATTRIBUTION if stem.lower().startswith("cesiumman") else None
    return Character(stem.lower(), armature, body, os.path.abspath(path), attribution, rank)


def join_meshes(meshes):
    if len(meshes) == 1:
        return meshes[0]
    with bpy.context.temp_override(active_object=meshes[0], selected_editable_objects=meshes,
                                   object=meshes[0]):
        bpy.ops.object.join()
    return meshes[0]


def gltf_joint_order(document, armature):
    """Names the importer's `Node_<i>` bones as make-dataset names unnamed glTF joints, and
    ranks the bones in its joint order (pre-order over the node tree), so that skeletons match
    and motions written by make-dataset map onto this rig by name."""
    skins = document.get("skins") or []
    if not skins:
        return {}
    nodes = document.get("nodes", [])
    skin = set(skins[0]["joints"])
    has_parent = {c for n in nodes for c in n.get("children", [])}
    stack = [n for n in range(len(nodes)) if n not in has_parent][::-1]
    order = []
    while stack:
        n = stack.pop()
        if n in skin:
            order.append(n)
        stack.extend(nodes[n].get("children", [])[::-1])
    rank = {}
    for j, node in enumerate(order):
        name = nodes[node].get("name")
        if not name and f"Node_{node}" in armature.data.bones:
            armature.data.bones[f"Node_{node}"].name = name = f"joint{j}"
        if name in armature.data.bones:
            rank[name] = j
    return rank


# The procedural figure: skin-modifier nodes (position in metres, radius) and bones between them.
# A stocky, Z-up, A-posed figure that faces -Y, unlike the slim T-posed CesiumMan.
def procedural_layout():
    nodes = {
        "pelvis": ((0.0, 0.0, 0.98), 0.185),
        "waist": ((0.0, 0.01, 1.13), 0.175),
        "chest": ((0.0, 0.0, 1.30), 0.18),
        "upper_chest": ((0.0, 0.0, 1.43), 0.15),
        "neck": ((0.0, 0.0, 1.53), 0.065),
        "head": ((0.0, -0.01, 1.63), 0.105),
        "head_top": ((0.0, -0.01, 1.81), 0.075),
    }
    edges = [("pelvis", "waist"), ("waist", "chest"), ("chest", "upper_chest"),
             ("upper_chest", "neck"), ("neck", "head"), ("head", "head_top")]
    bones = [("hips", "pelvis", "waist", None, False), ("spine", "waist", "chest", "hips", True),
             ("chest", "chest", "neck", "spine", True), ("neck", "neck", "head", "chest", True),
             ("head", "head", "head_top", "neck", True)]
    for side, s in (("L", 1.0), ("R", -1.0)):
        nodes.update({
            f"shoulder.{side}": ((0.21 * s, 0.0, 1.45), 0.065),
            f"elbow.{side}": ((0.44 * s, 0.01, 1.26), 0.048),
            f"wrist.{side}": ((0.64 * s, -0.02, 1.09), 0.036),
            f"fingers.{side}": ((0.75 * s, -0.03, 0.99), 0.028),
            f"hip.{side}": ((0.11 * s, 0.0, 0.92), 0.10),
            f"knee.{side}": ((0.12 * s, -0.01, 0.51), 0.068),
            f"ankle.{side}": ((0.13 * s, 0.02, 0.09), 0.048),
            f"toe.{side}": ((0.14 * s, -0.14, 0.035), 0.035),
        })
        edges += [("upper_chest", f"shoulder.{side}"), (f"shoulder.{side}", f"elbow.{side}"),
                  (f"elbow.{side}", f"wrist.{side}"), (f"wrist.{side}", f"fingers.{side}"),
                  ("pelvis", f"hip.{side}"), (f"hip.{side}", f"knee.{side}"),
                  (f"knee.{side}", f"ankle.{side}"), (f"ankle.{side}", f"toe.{side}")]
        bones += [(f"clavicle.{side}", "upper_chest", f"shoulder.{side}", "chest", False),
                  (f"upper_arm.{side}", f"shoulder.{side}", f"elbow.{side}", f"clavicle.{side}", True),
                  (f"forearm.{side}", f"elbow.{side}", f"wrist.{side}", f"upper_arm.{side}", True),
                  (f"hand.{side}", f"wrist.{side}", f"fingers.{side}", f"forearm.{side}", True),
                  (f"thigh.{side}", f"hip.{side}", f"knee.{side}", "hips", False),
                  (f"shin.{side}", f"knee.{side}", f"ankle.{side}", f"thigh.{side}", True),
                  (f"foot.{side}", f"ankle.{side}", f"toe.{side}", f"shin.{side}", True)]
    return nodes, edges, bones


def build_procedural():
    nodes, edges, bones = procedural_layout()
    body = procedural_body(nodes, edges)
    armature = procedural_armature(nodes, bones)
    bind_with_bone_heat(body, armature)
    paint_procedural_skin(body)
    return Character("procedural", armature, body, "procedural")


def procedural_body(nodes, edges):
    """A closed, smooth surface around the node graph: Skin modifier, then subdivision."""
    names = list(nodes)
    index = {n: i for i, n in enumerate(names)}
    mesh = bpy.data.meshes.new("skeleton_graph")
    mesh.from_pydata([nodes[n][0] for n in names], [(index[a], index[b]) for a, b in edges], [])
    graph = bpy.data.objects.new("skeleton_graph", mesh)
    bpy.context.scene.collection.objects.link(graph)
    graph.modifiers.new("skin", "SKIN")
    for n, i in index.items():
        skin = mesh.skin_vertices[0].data[i]
        skin.radius = (nodes[n][1], nodes[n][1])
        skin.use_root = n == "pelvis"
    graph.modifiers.new("smooth", "SUBSURF").levels = 2
    depsgraph = bpy.context.evaluated_depsgraph_get()
    surface = bpy.data.meshes.new_from_object(graph.evaluated_get(depsgraph))
    bpy.data.objects.remove(graph)
    bpy.data.meshes.remove(mesh)
    surface.name = "procedural_body"
    surface.polygons.foreach_set("use_smooth", [True] * len(surface.polygons))
    body = bpy.data.objects.new("procedural_body", surface)
    bpy.context.scene.collection.objects.link(body)
    return body


def procedural_armature(nodes, bones):
    data = bpy.data.armatures.new("procedural_rig")
    armature = bpy.data.objects.new("procedural_rig", data)
    bpy.context.scene.collection.objects.link(armature)
    bpy.context.view_layer.objects.active = armature
    bpy.ops.object.mode_set(mode="EDIT")
    for name, head, tail, parent, connect in bones:
        bone = data.edit_bones.new(name)
        bone.head, bone.tail = nodes[head][0], nodes[tail][0]
        if parent:
            bone.parent = data.edit_bones[parent]
            bone.use_connect = connect
    bpy.ops.object.mode_set(mode="OBJECT")
    return armature


def bind_with_bone_heat(body, armature):
    """Blender's automatic (bone heat) weights; vertices it leaves unweighted take the weights of
    their nearest weighted vertex, so that every vertex follows the skeleton."""
    bpy.ops.object.select_all(action="DESELECT")
    body.select_set(True)
    armature.select_set(True)
    bpy.context.view_layer.objects.active = armature
    bpy.ops.object.parent_set(type="ARMATURE_AUTO")
    names = [g.name for g in body.vertex_groups]
    weights = vertex_group_weights(body, names)
    empty = weights.sum(axis=1) < 1e-4
    if empty.all():
        raise CaptureError("bone heat weighting gave no vertex any weight")
    if empty.any():
        co = mesh_coordinates(body.data)
        donors = np.flatnonzero(~empty)
        for v in np.flatnonzero(empty):
            nearest = donors[np.argmin(((co[donors] - co[v]) ** 2).sum(axis=1))]
            for j, w in enumerate(weights[nearest]):
                if w > 0:
                    body.vertex_groups[names[j]].add([int(v)], float(w), "REPLACE")
        print(f"bone heat left {int(empty.sum())} vertices unweighted; they took their nearest neighbour's weights")


def paint_procedural_skin(body):
    """Vertex colours with some low-frequency pattern (photometric cues), dark shoes and hair."""
    co = mesh_coordinates(body.data)
    tone = np.array([0.80, 0.62, 0.50])
    pattern = 0.5 + 0.5 * np.sin(9.0 * co[:, 0] + 2.0) * np.sin(7.0 * co[:, 1] + 1.0) * np.sin(11.0 * co[:, 2])
    srgb = tone[None, :] * (0.82 + 0.18 * pattern[:, None])
    srgb[co[:, 2] < 0.13] = [0.20, 0.16, 0.14]
    srgb[co[:, 2] > 1.70] = [0.25, 0.17, 0.10]
    set_point_colours(body, srgb, "skin")


def set_point_colours(obj, srgb, material_name):
    """Stores sRGB vertex colours as a colour attribute and shades the object with them."""
    mesh = obj.data
    attribute = mesh.color_attributes.new(name="albedo", type="FLOAT_COLOR", domain="POINT")
    rgba = np.ones((len(mesh.vertices), 4))
    rgba[:, :3] = srgb_to_linear(srgb)
    attribute.data.foreach_set("color", rgba.astype(np.float32).ravel())
    material = bpy.data.materials.new(material_name)
    material.use_nodes = True
    tree = material.node_tree
    shader = next(n for n in tree.nodes if n.type == "BSDF_PRINCIPLED")
    shader.inputs["Roughness"].default_value = 0.65
    colour = tree.nodes.new("ShaderNodeAttribute")
    colour.attribute_name = "albedo"
    tree.links.new(colour.outputs["Color"], shader.inputs["Base Color"])
    mesh.materials.clear()
    mesh.materials.append(material)


def load_character(args):
    if args.character == "procedural":
        character = build_procedural()
    else:
        character = load_gltf(args.character)
    if args.name:
        character.name = args.name
    return character


# ----------------------------------------------------------------------------------------------
# Rig


class Rig:
    """The armature's joints in skeleton order with their rest placement in world space."""

    def __init__(self, armature, names):
        self.armature = armature
        self.names = names
        bones = armature.data.bones
        self.parents = [names.index(bones[n].parent.name) if bones[n].parent else -1 for n in names]
        self.children = [[c for c in range(len(names)) if self.parents[c] == j] for j in range(len(names))]
        world = to_numpy(armature.matrix_world)
        self.armature_rotation, scale = polar_rotation(world[:3, :3])
        self.scale = float(scale.mean())
        # Bone rest frames (armature space, orthonormal) and their world placement.
        self.local_rest = np.array([to_numpy(bones[n].matrix_local)[:3, :3] for n in names])
        self.rest_world = np.array([world @ to_numpy(bones[n].matrix_local) for n in names])
        self.rest_rotation = np.array([self.armature_rotation @ r for r in self.local_rest])
        self.head = self.rest_world[:, :3, 3].copy()
        self.tail = np.array([(world @ np.append(np.array(bones[n].tail_local), 1.0))[:3] for n in names])

    def __len__(self):
        return len(self.names)

    def direction(self, j):
        """Unit direction of bone j in its own rest frame: towards its first child, else its tail."""
        target = self.head[self.children[j][0]] if self.children[j] else self.tail[j]
        d = self.rest_rotation[j].T @ (target - self.head[j])
        n = np.linalg.norm(d)
        return d / n if n > 1e-9 else np.array([0.0, 1.0, 0.0])

    def length(self, j):
        target = self.head[self.children[j][0]] if self.children[j] else self.tail[j]
        return float(np.linalg.norm(target - self.head[j]))


def prepare_rig(character, skinning):
    """Puts the rig in its rest pose and checks that Blender deforms it the way the dataset's
    skeleton can describe: rigid bones, single-segment bones, one armature modifier."""
    armature, body = character.armature, character.body
    world = to_numpy(armature.matrix_world)
    _, scale = polar_rotation(world[:3, :3])
    if scale.max() - scale.min() > 1e-5 * scale.max():
        raise CaptureError(f"armature '{armature.name}' is scaled non-uniformly ({scale}); apply its scale first")
    for bone in armature.data.bones:
        if bone.use_deform and bone.bbone_segments > 1:
            raise CaptureError(f"bone '{bone.name}' is a B-bone ({bone.bbone_segments} segments); "
                               "its curved deformation has no joint in the dataset's skeleton")
        if not bone.use_inherit_rotation or bone.inherit_scale != "FULL":
            raise CaptureError(f"bone '{bone.name}' does not inherit its parent's rotation and scale")
    for pose_bone in armature.pose.bones:
        if len(pose_bone.constraints):
            raise CaptureError(f"bone '{pose_bone.name}' has constraints; bake them into the motion first")
        pose_bone.rotation_mode = "QUATERNION"
        pose_bone.location = (0, 0, 0)
        pose_bone.rotation_quaternion = (1, 0, 0, 0)
        pose_bone.scale = (1, 1, 1)
    modifiers = list(body.modifiers)
    if len(modifiers) != 1 or modifiers[0].type != "ARMATURE" or modifiers[0].object != armature:
        raise CaptureError(f"mesh '{body.name}' must have exactly one modifier, an Armature modifier "
                           f"on '{armature.name}' (found {[m.type for m in modifiers]})")
    configure_armature_modifier(modifiers[0], skinning)


def configure_armature_modifier(modifier, skinning):
    modifier.use_vertex_groups = True
    modifier.use_bone_envelopes = False  # envelopes would add weights that weights.npy does not hold
    modifier.use_multi_modifier = False
    modifier.use_deform_preserve_volume = skinning == "preserve-volume"


def joint_order(character):
    """Bones parents first; among the bones ready to be listed, the first in the glTF's joint
    order (which make-dataset uses), else the one whose vertex group comes first."""
    armature, body = character.armature, character.body
    bones = list(armature.data.bones)
    roots = [b for b in bones if b.parent is None]
    if len(roots) != 1:
        raise CaptureError(f"armature '{armature.name}' has {len(roots)} root bones "
                           f"({[b.name for b in roots]}); the dataset's skeleton has one root")
    group = {g.name: g.index for g in body.vertex_groups}
    late = len(bones)
    rank = {b.name: (character.joint_rank.get(b.name, late), group.get(b.name, late), i) for i, b in enumerate(bones)}
    order, ready = [], [roots[0]]
    while ready:
        ready.sort(key=lambda b: rank[b.name])
        bone = ready.pop(0)
        order.append(bone.name)
        ready.extend(bone.children)
    return order


def vertex_group_weights(obj, names):
    """[V, len(names)] weights of the vertex groups called `names` (other groups ignored)."""
    column = {g.index: names.index(g.name) for g in obj.vertex_groups if g.name in names}
    weights = np.zeros((len(obj.data.vertices), len(names)))
    for v in obj.data.vertices:
        for g in v.groups:
            j = column.get(g.group)
            if j is not None:
                weights[v.index, j] += g.weight
    return weights


def skinning_weights(character, rig):
    """The weights Blender's Armature modifier uses, normalised per vertex as it does."""
    bones = character.armature.data.bones
    deform = [n if bones[n].use_deform else None for n in rig.names]
    raw = vertex_group_weights(character.body, [n or "" for n in deform])
    raw[:, [j for j, n in enumerate(deform) if n is None]] = 0.0
    total = raw.sum(axis=1)
    if (total <= 1e-4).any():
        v = int(np.flatnonzero(total <= 1e-4)[0])
        raise CaptureError(f"{int((total <= 1e-4).sum())} vertices of '{character.body.name}' (first: {v}) have "
                           "no deforming bone weights; Blender would leave them behind")
    return raw / total[:, None]


def mesh_coordinates(mesh, matrix=None):
    co = np.empty(len(mesh.vertices) * 3, dtype=np.float32)
    mesh.vertices.foreach_get("co", co)
    co = co.reshape(-1, 3).astype(np.float64)
    if matrix is not None:
        co = co @ matrix[:3, :3].T + matrix[:3, 3]
    return co


def rest_surface(obj):
    """World positions of a mesh in the rest pose (the armature deforms nothing there)."""
    return mesh_coordinates(obj.data, to_numpy(obj.matrix_world))


class Roles:
    """Which joints are torso, neck, arms and legs, found from the hierarchy and the rest pose,
    so that random motion can give each a plausible range and hinge."""

    def __init__(self, rig, weights, body_rest):
        self.role = ["other"] * len(rig)
        self.role[0] = "root"
        self.up = np.array([0.0, 0.0, 1.0])
        top = int(np.argmax(rig.head[:, 2]))
        path = [top]
        while rig.parents[path[-1]] >= 0:
            path.append(rig.parents[path[-1]])
        path.reverse()  # root ... head
        on_path = set(path)
        subtree_low = [min(rig.head[k, 2] for k in descendants(rig, j)) for j in range(len(rig))]
        self.arms, self.legs = [], []
        first_arm_branch = None
        for i, j in enumerate(path):
            for c in rig.children[j]:
                if c in on_path:
                    continue
                chain = limb_chain(rig, c)
                if subtree_low[c] < rig.head[0, 2] - 0.1 * (rig.head[top, 2] - subtree_low[0] + 1e-9):
                    self.legs.append(chain)
                else:
                    self.arms.append(chain)
                    first_arm_branch = i if first_arm_branch is None else min(first_arm_branch, i)
        chest = first_arm_branch if first_arm_branch is not None else len(path) // 2
        for i, j in enumerate(path[1:], start=1):
            self.role[j] = "torso" if i <= chest else "neck"
        for chain in self.arms:
            self.assign(rig, chain, ["clavicle", "upper_arm", "forearm", "hand"])
        for chain in self.legs:
            self.assign(rig, chain, ["hip", "thigh", "shin", "foot"])
        self.forward = facing_direction(rig, self, weights, body_rest)
        self.lateral = np.cross(self.forward, self.up)

    def assign(self, rig, chain, names):
        """The two longest consecutive bones (the last one excluded) are the limb's long bones."""
        pre, first, second, post = names
        if len(chain) < 3:
            for j in chain:
                self.role[j] = post
            return
        sums = [rig.length(chain[i]) + rig.length(chain[i + 1]) for i in range(len(chain) - 2)]
        i = int(np.argmax(sums))
        for k, j in enumerate(chain):
            self.role[j] = pre if k < i else first if k == i else second if k == i + 1 else post


def descendants(rig, j):
    out, stack = [], [j]
    while stack:
        k = stack.pop()
        out.append(k)
        stack.extend(rig.children[k])
    return out


def limb_chain(rig, j):
    """Bones from `j` down the limb, following the child with the largest subtree."""
    chain = [j]
    while rig.children[chain[-1]]:
        chain.append(max(rig.children[chain[-1]], key=lambda c: len(descendants(rig, c))))
    return chain


def facing_direction(rig, roles, weights, body_rest):
    """Horizontal direction the character faces: from the ankles towards the toes."""
    directions = []
    for chain in roles.legs:
        feet = [j for j in chain if roles.role[j] == "foot"]
        if not feet:
            continue
        owned = np.isin(np.argmax(weights, axis=1), [descendants(rig, feet[0])])
        if owned.sum() < 3:
            continue
        d = body_rest[owned].mean(axis=0) - rig.head[feet[0]]
        d[2] = 0.0
        if np.linalg.norm(d) > 1e-6:
            directions.append(d / np.linalg.norm(d))
    if not directions:
        return np.array([0.0, -1.0, 0.0])  # Blender's front view looks along +Y at a figure facing -Y
    d = np.mean(directions, axis=0)
    return d / np.linalg.norm(d)


# ----------------------------------------------------------------------------------------------
# Garment


def add_skirt(character, rig, roles, body_weights, body_rest, quick):
    """A flared tube from the waist to above the knees, pinned at the waistband, skinned to the
    body's nearest vertices (so the pins follow the hips) and simulated as cloth against the body."""
    hips = [chain[[roles.role[j] for j in chain].index("thigh")] for chain in roles.legs
            if "thigh" in [roles.role[j] for j in chain]]
    knees = [chain[[roles.role[j] for j in chain].index("shin")] for chain in roles.legs
             if "shin" in [roles.role[j] for j in chain]]
    if not hips or not knees:
        raise CaptureError("--garment skirt needs a rig with two-bone legs (thigh and shin)")
    hip_z = max(rig.head[0, 2], float(np.mean(rig.head[hips, 2])))
    knee_z = float(np.mean(rig.head[knees, 2]))
    top_z = hip_z + 0.2 * (hip_z - knee_z)
    bottom_z = knee_z + 0.25 * (hip_z - knee_z)
    arms = set(j for chain in roles.arms for j in descendants(rig, chain[0]))
    trunk = ~np.isin(np.argmax(body_weights, axis=1), list(arms))
    rings, segments = (10, 32) if quick else (24, 64)
    positions, faces, pins = skirt_tube(body_rest[trunk], top_z, bottom_z, rings, segments)

    mesh = bpy.data.meshes.new("skirt")
    mesh.from_pydata(positions.tolist(), [], faces)
    mesh.polygons.foreach_set("use_smooth", [True] * len(mesh.polygons))
    skirt = bpy.data.objects.new("skirt", mesh)
    bpy.context.scene.collection.objects.link(skirt)
    pin = skirt.vertex_groups.new(name="waistband")
    for v, w in pins.items():
        pin.add([v], w, "REPLACE")

    # Weights of the nearest body vertex (not of an arm hanging beside the skirt): the pinned band
    # follows the hips, and template/weights.npy gives the skirt the skinning the body would give it.
    candidates = np.flatnonzero(trunk)
    nearest = np.array([candidates[np.argmin(((body_rest[candidates] - p) ** 2).sum(axis=1))] for p in positions])
    weights = body_weights[nearest]
    for j, name in enumerate(rig.names):
        members = np.flatnonzero(weights[:, j] > 0)
        if len(members):
            group = skirt.vertex_groups.new(name=name)
            for v in members:
                group.add([int(v)], float(weights[v, j]), "REPLACE")
    skirt.modifiers.new("armature", "ARMATURE").object = character.armature
    paint_skirt(skirt, positions, segments)
    configure_cloth(skirt, character.body)
    return skirt, weights


def to_matrix(array):
    return mathutils.Matrix([list(row) for row in array])


def skirt_tube(trunk, top_z, bottom_z, rings, segments):
    """Ring-major vertices of a tube that clears the body at every height by a margin, hugging
    the hips and flaring towards the hem; outward-facing quads between rings; pin weights of the
    top rings."""
    band = np.abs(trunk[:, 2] - top_z) < 0.04
    if band.sum() < 3:
        raise CaptureError("found no body surface at the waist for the skirt")
    centre = (trunk[band, :2].min(axis=0) + trunk[band, :2].max(axis=0)) / 2.0
    radial = np.linalg.norm(trunk[:, :2] - centre, axis=1)
    heights = np.linspace(top_z, bottom_z, rings)
    step = (top_z - bottom_z) / max(rings - 1, 1)
    radii = []
    for z in heights:
        near = np.abs(trunk[:, 2] - z) < max(step, 0.02)
        radii.append((radial[near].max() if near.any() else 0.0) + 0.012)
    radii = np.maximum.accumulate(np.array(radii))  # never narrower below: a skirt falls
    t = (top_z - heights) / (top_z - bottom_z)
    radii = np.maximum(radii, radii[0] * (1.0 + 0.45 * t)) + 0.01 * t
    angles = np.linspace(0.0, 2.0 * math.pi, segments, endpoint=False)
    positions = np.array([[centre[0] + r * math.cos(a), centre[1] + r * math.sin(a), z]
                          for z, r in zip(heights, radii) for a in angles])
    # Wound so that normals point away from the axis, as a closed body's point outwards.
    faces = [(k * segments + s, (k + 1) * segments + s,
              (k + 1) * segments + (s + 1) % segments, k * segments + (s + 1) % segments)
             for k in range(rings - 1) for s in range(segments)]
    pins = {v: 1.0 for v in range(segments)}
    pins.update({segments + v: 0.6 for v in range(segments)})
    return positions, faces, pins


def paint_skirt(skirt, positions, segments):
    """Fabric colour with vertical stripes, so the cloth's motion shows in the images."""
    stripe = (np.arange(len(positions)) % segments) // max(segments // 16, 1) % 2
    srgb = np.where(stripe[:, None] == 1, [[0.20, 0.30, 0.62]], [[0.72, 0.74, 0.80]])
    set_point_colours(skirt, srgb, "clothing")


def configure_cloth(skirt, body):
    body.modifiers.new("collision", "COLLISION")  # after the Armature modifier: collides with the posed body
    body.collision.thickness_outer = 0.008
    body.collision.cloth_friction = 5.0
    cloth = skirt.modifiers.new("cloth", "CLOTH")
    settings = cloth.settings
    settings.quality = 8
    settings.mass = 0.2
    settings.air_damping = 1.0
    settings.tension_stiffness = settings.compression_stiffness = 15.0
    settings.shear_stiffness = 5.0
    settings.bending_stiffness = 0.5
    settings.vertex_group_mass = "waistband"
    settings.pin_stiffness = 1.0
    cloth.collision_settings.use_collision = True
    cloth.collision_settings.distance_min = 0.008
    cloth.collision_settings.collision_quality = 3
    cloth.collision_settings.use_self_collision = False


# ----------------------------------------------------------------------------------------------
# Motion: world rotation of every joint per frame (F, J, 3, 3) and the root's displacement (F, 3)


# Random amplitudes (radians) per role: bend about two axes across the bone, twist about it.
RANGES = {
    "root": (0.08, 0.08, 0.08), "torso": (0.2, 0.2, 0.15), "neck": (0.25, 0.25, 0.3),
    "clavicle": (0.15, 0.15, 0.05), "upper_arm": (0.6, 0.6, 0.3), "forearm": (1.1, 0.1, 0.2),
    "hand": (0.4, 0.4, 0.2), "hip": (0.1, 0.1, 0.05), "thigh": (0.45, 0.35, 0.15),
    "shin": (0.9, 0.05, 0.05), "foot": (0.3, 0.2, 0.1),
}
TWIST_RANGES = {"torso": 0.6, "forearm": 1.5}
# Hinges bend one way only: knees bring the shin back, elbows the forearm forward.
HINGES = {"shin": -1.0, "forearm": 1.0}


def frame_plan(train, test, fps):
    """Amplitude scale of every frame: 0 at the canonical frame, up to 1 over RAMP_SECONDS,
    up to TEST_RANGE_SCALE over the first test frames."""
    frames = np.arange(train + test)
    ramp = max(1, min(round(RAMP_SECONDS * fps), (train - 1) // 2))
    scale = smoothstep(frames / ramp)
    test_ramp = max(1, min(TEST_RAMP_FRAMES, test))
    k = frames - train + 1
    scale = np.where(frames >= train, 1.0 + (TEST_RANGE_SCALE - 1.0) * smoothstep(k / test_ramp), scale)
    scale[0] = 0.0
    return scale


def bone_axes(rig, roles, j):
    """Bend, second bend and twist axes of joint j in its rest frame; a hinge's bend axis is
    the body's lateral axis, signed so that a positive bend folds the limb the natural way."""
    twist = rig.direction(j)
    lateral = rig.rest_rotation[j].T @ roles.lateral
    bend = lateral - twist * (lateral @ twist)
    if np.linalg.norm(bend) < 1e-3:
        bend = np.cross(twist, [1.0, 0.0, 0.0] if abs(twist[0]) < 0.9 else [0.0, 0.0, 1.0])
    bend /= np.linalg.norm(bend)
    sign = HINGES.get(roles.role[j])
    if sign is not None:
        tail_motion = rig.rest_rotation[j] @ np.cross(bend, twist)
        if sign * (tail_motion @ roles.forward) < 0:
            bend = -bend
    return np.array([bend, np.cross(twist, bend), twist])


def random_motion(rig, roles, train, test, fps, seed, twists):
    """Smooth random poses: per joint and axis, a mean of three sinusoids (0.15-0.8 Hz, random
    phases) times the role's range; the root turns slowly about the vertical and sways."""
    rng = np.random.default_rng(seed)
    count = train + test
    t = np.arange(count) / fps
    scale = frame_plan(train, test, fps)
    local = np.zeros((count, len(rig), 3))
    for j in range(len(rig)):
        role = roles.role[j]
        inner = bool(rig.children[j])
        amplitude = np.array(RANGES.get(role, (0.3, 0.3, 0.1) if inner else (0.2, 0.2, 0.06)))
        if twists and role in TWIST_RANGES:
            amplitude[2] = TWIST_RANGES[role]
        frequency = rng.uniform(0.15, 0.8, size=(3, 3))
        phase = rng.uniform(0.0, 2.0 * math.pi, size=(3, 3))
        waves = np.sin(2.0 * math.pi * frequency[None] * t[:, None, None] + phase[None]).mean(axis=2)
        values = waves * amplitude
        if role in HINGES:
            values[:, 0] = amplitude[0] * (0.5 + 0.5 * waves[:, 0])
        values *= scale[:, None]
        local[:, j] = values @ bone_axes(rig, roles, j)
    yaw_rate = rng.uniform(-0.6, 0.6)
    yaw_angle = yaw_rate * np.cumsum(scale) / fps  # the turn starts from rest as smoothly as the rest
    sway = 0.03 * scale[:, None] * (np.sin(0.7 * t)[:, None] * roles.lateral
                                    + np.sin(0.5 * t)[:, None] * roles.forward)
    world = np.zeros((count, len(rig), 3, 3))
    for f in range(count):
        yaw = matrix_from_axis_angle(roles.up * yaw_angle[f])
        for j in range(len(rig)):
            pose = matrix_from_axis_angle(local[f, j])
            p = rig.parents[j]
            if p < 0:
                world[f, j] = yaw @ rig.rest_rotation[j] @ pose
            else:
                world[f, j] = world[f, p] @ rig.rest_rotation[p].T @ rig.rest_rotation[j] @ pose
    return world, sway


def read_skeleton(path):
    with open(path) as f:
        joints = json.load(f)["joints"]
    names = [j["name"] for j in joints]
    parents = [int(j["parent"]) for j in joints]
    offsets = np.array([j["offset"] for j in joints], dtype=np.float64)
    rest = np.array([matrix_from_quat(j.get("rotation", [0, 0, 0, 1])) for j in joints])
    return names, parents, offsets, rest


def forward_kinematics(parents, offsets, rest, rotations, root_translation):
    """World rotations and positions: local = T(offset [+ t]) R(rest) R(pose), parents first."""
    rotation = np.zeros((len(parents), 3, 3))
    position = np.zeros((len(parents), 3))
    for j, p in enumerate(parents):
        local = rest[j] @ matrix_from_axis_angle(rotations[j])
        if p < 0:
            rotation[j], position[j] = local, offsets[j] + root_translation
        else:
            rotation[j] = rotation[p] @ local
            position[j] = position[p] + rotation[p] @ offsets[j]
    return rotation, position


def motion_from_file(path, skeleton_path, rig, count):
    """The motion of a motion.json for a skeleton whose joints share names with the rig: each
    joint turns in the world as its namesake turns from its rest pose. Frame 0 stays the rest
    pose (the canonical frame); the file's frames, in order, become frames 1, 2, ..."""
    skeleton_path = skeleton_path or os.path.join(os.path.dirname(os.path.abspath(path)), "skeleton.json")
    if not os.path.isfile(skeleton_path):
        raise CaptureError(f"{skeleton_path}: the skeleton of --motion {path} is needed; name it with --motion-skeleton")
    names, parents, offsets, rest = read_skeleton(skeleton_path)
    with open(path) as f:
        frames = sorted(json.load(f)["frames"], key=lambda fr: fr["frame"])
    if len(frames) < count - 1:
        raise CaptureError(f"{path}: {len(frames)} frames, but the capture needs {count - 1} after its rest frame")
    source = {n: i for i, n in enumerate(names)}
    if rig.names[0] not in source:
        raise CaptureError(f"{skeleton_path}: no joint named '{rig.names[0]}' (the rig's root)")
    matched = [source.get(n) for n in rig.names]
    print(f"motion {path}: {sum(m is not None for m in matched)} of {len(rig)} joints found by name")
    rest_rotation, rest_position = forward_kinematics(parents, offsets, rest, np.zeros((len(names), 3)), np.zeros(3))
    world = np.zeros((count, len(rig), 3, 3))
    displacement = np.zeros((count, 3))
    for f in range(count):
        if f == 0:
            rotation, position = rest_rotation, rest_position
        else:
            entry = frames[f - 1]
            rotation, position = forward_kinematics(parents, offsets, rest, np.array(entry["rotations"], dtype=np.float64),
                                                    np.array(entry["root_translation"], dtype=np.float64))
        displacement[f] = position[matched[0]] - rest_position[matched[0]]
        for j, s in enumerate(matched):
            p = rig.parents[j]
            if s is not None:
                world[f, j] = rotation[s] @ rest_rotation[s].T @ rig.rest_rotation[j]
            elif p < 0:
                world[f, j] = rig.rest_rotation[j]
            else:
                world[f, j] = world[f, p] @ rig.rest_rotation[p].T @ rig.rest_rotation[j]
    return world, displacement


def pose_basis(rig, world, displacement):
    """Blender's pose channels for world joint rotations: a bone's basis B satisfies
    R_world(bone) = R_world(parent) L_parent^T L_bone B (L: rest frames in armature space)."""
    count = len(world)
    quats = np.zeros((count, len(rig), 4))
    location = np.zeros((count, 3))
    armature_rotation = rig.armature_rotation
    for f in range(count):
        for j, p in enumerate(rig.parents):
            if p < 0:
                basis = rig.local_rest[j].T @ armature_rotation.T @ world[f, j]
            else:
                basis = rig.local_rest[j].T @ rig.local_rest[p] @ world[f, p].T @ world[f, j]
            x, y, z, w = quat_from_matrix(basis)
            q = np.array([w, x, y, z])
            if f and q @ quats[f - 1, j] < 0:
                q = -q  # the shorter way between keys
            quats[f, j] = q
        location[f] = rig.local_rest[0].T @ armature_rotation.T @ displacement[f] / rig.scale
    return quats, location


def keyframe_motion(armature, rig, quats, location, first_frame):
    """One linear key per frame on every bone's quaternion and the root's location."""
    action = bpy.data.actions.new("capture_motion")
    armature.animation_data_create()
    armature.animation_data.action = action
    frames = first_frame + np.arange(len(quats), dtype=np.float64)

    def curve(path, index, group, values):
        fcurve = action.fcurves.new(path, index=index, action_group=group)
        fcurve.keyframe_points.add(len(values))
        co = np.empty(2 * len(values))
        co[0::2], co[1::2] = frames, values
        fcurve.keyframe_points.foreach_set("co", co)
        fcurve.keyframe_points.foreach_set("interpolation", [1] * len(values))  # LINEAR
        fcurve.update()

    for j, name in enumerate(rig.names):
        path = f'pose.bones["{bpy.utils.escape_identifier(name)}"]'
        for i in range(4):
            curve(path + ".rotation_quaternion", i, name, quats[:, j, i])
    root = f'pose.bones["{bpy.utils.escape_identifier(rig.names[0])}"].location'
    for i in range(3):
        curve(root, i, rig.names[0], location[:, i])


# ----------------------------------------------------------------------------------------------
# Simulation and read-back


class Sequence:
    """What Blender computed for every capture frame: surfaces and bone matrices (world)."""

    def __init__(self):
        self.body = []
        self.skirt = []
        self.bones = []
        self.triangles = None


def evaluated_surface(obj, depsgraph):
    evaluated = obj.evaluated_get(depsgraph)
    mesh = evaluated.to_mesh()
    co = mesh_coordinates(mesh, to_numpy(evaluated.matrix_world))
    mesh.calc_loop_triangles()
    triangles = np.empty(len(mesh.loop_triangles) * 3, dtype=np.int32)
    mesh.loop_triangles.foreach_get("vertices", triangles)
    evaluated.to_mesh_clear()
    return co, triangles.reshape(-1, 3)


def simulate(scene, character, skirt, rig, count, first_frame):
    """Steps through every frame in order (the cloth needs each previous frame) and records the
    deformed surfaces and bones of the capture frames."""
    scene.frame_start, scene.frame_end = 1, first_frame + count - 1
    if skirt is not None:
        cache = next(m for m in skirt.modifiers if m.type == "CLOTH").point_cache
        cache.frame_start, cache.frame_end = 1, scene.frame_end
    sequence = Sequence()
    start = 1 if skirt is not None else first_frame
    for frame in range(start, scene.frame_end + 1):
        scene.frame_set(frame)
        if frame < first_frame:
            continue
        depsgraph = bpy.context.evaluated_depsgraph_get()
        body, body_triangles = evaluated_surface(character.body, depsgraph)
        sequence.body.append(body)
        triangles = [body_triangles]
        if skirt is not None:
            cloth, cloth_triangles = evaluated_surface(skirt, depsgraph)
            sequence.skirt.append(cloth)
            triangles.append(cloth_triangles + len(body))
        if sequence.triangles is None:
            sequence.triangles = np.concatenate(triangles)
        armature = character.armature.evaluated_get(depsgraph)
        world = to_numpy(armature.matrix_world)
        sequence.bones.append(np.array([world @ to_numpy(armature.pose.bones[n].matrix) for n in rig.names]))
    return sequence


def surfaces(sequence):
    """[F, V, 3] world positions of body (then skirt) vertices."""
    if sequence.skirt:
        return np.array([np.concatenate([b, s]) for b, s in zip(sequence.body, sequence.skirt)])
    return np.array(sequence.body)


def skeleton_and_motion(rig, bones):
    """skeleton.json and motion.json entries from world bone matrices per frame (frame 0 is the
    rest pose), checking that no bone but the root translates and that no bone scales."""
    rest_rotation, rest_head = rig.rest_rotation, rig.head
    joints = []
    for j, p in enumerate(rig.parents):
        if p < 0:
            offset, rotation = rest_head[j], rest_rotation[j]
        else:
            offset = rest_rotation[p].T @ (rest_head[j] - rest_head[p])
            rotation = rest_rotation[p].T @ rest_rotation[j]
        x, y, z, w = quat_from_matrix(rotation)
        joints.append({"name": rig.names[j], "parent": p, "offset": offset.tolist(), "rotation": [x, y, z, w]})
    frames = []
    size = float(np.ptp(rest_head, axis=0).max()) or 1.0
    for f, matrices in enumerate(bones):
        rotations = []
        world = []
        for j, p in enumerate(rig.parents):
            r, s = polar_rotation(matrices[j][:3, :3])
            if np.abs(s - rig.scale).max() > 1e-4 * rig.scale:
                raise CaptureError(f"frame {f}: bone '{rig.names[j]}' is scaled ({s / rig.scale}); "
                                   "the dataset's joints only rotate")
            world.append(r)
            if p < 0:
                pose = rest_rotation[j].T @ r
            else:
                head = matrices[p][:3, 3] + world[p] @ np.array(joints[j]["offset"])
                error = np.linalg.norm(head - matrices[j][:3, 3])
                if error > 1e-5 * size:
                    raise CaptureError(f"frame {f}: bone '{rig.names[j]}' moves {error:.2e} m away from its parent; "
                                       "only the root may translate")
                local_rest = rest_rotation[p].T @ rest_rotation[j]
                pose = local_rest.T @ world[p].T @ r
            rotations.append(axis_angle_from_matrix(pose).tolist())
        frames.append({"frame": f, "root_translation": (matrices[0][:3, 3] - rest_head[0]).tolist(),
                       "rotations": rotations})
    return joints, frames


def joint_error(joints, frames, bones):
    """Largest distance (m) and rotation difference (rad) between our forward kinematics of the
    written skeleton and motion and Blender's bones."""
    parents = [j["parent"] for j in joints]
    offsets = np.array([j["offset"] for j in joints])
    rest = np.array([matrix_from_quat(j["rotation"]) for j in joints])
    distance = angle = 0.0
    for frame, matrices in zip(frames, bones):
        rotation, position = forward_kinematics(parents, offsets, rest, np.array(frame["rotations"]),
                                                np.array(frame["root_translation"]))
        for j in range(len(joints)):
            blender, _ = polar_rotation(matrices[j][:3, :3])
            distance = max(distance, float(np.linalg.norm(position[j] - matrices[j][:3, 3])))
            angle = max(angle, float(np.linalg.norm(axis_angle_from_matrix(rotation[j].T @ blender))))
    return distance, angle


# ----------------------------------------------------------------------------------------------
# Rendering


@contextlib.contextmanager
def quiet_stdout():
    """Hides Cycles' per-render progress lines (written by C code to fd 1)."""
    sys.stdout.flush()
    saved = os.dup(1)
    null = os.open(os.devnull, os.O_WRONLY)
    os.dup2(null, 1)
    try:
        yield
    finally:
        sys.stdout.flush()
        os.dup2(saved, 1)
        os.close(null)
        os.close(saved)


def render_proxy(obj, name, label):
    """A static copy of `obj`'s evaluated mesh (materials, UVs, colours) placed in world space,
    whose vertices the render loop sets to each frame's recorded surface: the images show exactly
    the ground truth, without re-evaluating the armature or the cloth."""
    depsgraph = bpy.context.evaluated_depsgraph_get()
    mesh = bpy.data.meshes.new_from_object(obj.evaluated_get(depsgraph), preserve_all_data_layers=True,
                                           depsgraph=depsgraph)
    mesh.name = name
    proxy = bpy.data.objects.new(name, mesh)
    bpy.context.scene.collection.objects.link(proxy)
    if not mesh.materials:
        material = bpy.data.materials.new(name + "_material")
        mesh.materials.append(material)
    for material in mesh.materials:
        if material is not None:
            material.pass_index = label
    return proxy


def set_positions(proxy, positions):
    proxy.data.vertices.foreach_set("co", positions.astype(np.float32).ravel())
    proxy.data.update()


def remove_objects(keep):
    for obj in list(bpy.data.objects):
        if obj not in keep:
            bpy.data.objects.remove(obj)


def configure_render(scene, args, scratch):
    scene.render.engine = "CYCLES"
    cycles = scene.cycles
    cycles.device = "CPU"
    cycles.samples = args.samples
    cycles.use_adaptive_sampling = False
    cycles.use_denoising = False
    cycles.seed = args.seed
    cycles.use_animated_seed = False
    cycles.max_bounces = args.bounces
    cycles.diffuse_bounces = min(args.bounces, 4)
    cycles.glossy_bounces = min(args.bounces, 4)
    cycles.transmission_bounces = min(args.bounces, 4)
    cycles.transparent_max_bounces = 8
    scene.render.film_transparent = True
    scene.render.resolution_x = scene.render.resolution_y = args.res
    scene.render.resolution_percentage = 100
    scene.render.use_persistent_data = True
    scene.view_settings.view_transform = "Standard"
    scene.view_layers[0].use_pass_material_index = True
    scene.frame_current = 1
    # The compositor writes the linear RGBA and the material index of each render to EXR files.
    scene.use_nodes = True
    tree = scene.node_tree
    for node in list(tree.nodes):
        tree.nodes.remove(node)
    layers = tree.nodes.new("CompositorNodeRLayers")
    output = tree.nodes.new("CompositorNodeOutputFile")
    output.base_path = scratch
    output.format.file_format = "OPEN_EXR"
    output.format.color_depth = "32"
    output.format.color_mode = "RGBA"
    output.file_slots.clear()
    output.file_slots.new("rgba_")
    output.file_slots.new("index_")
    tree.links.new(layers.outputs["Image"], output.inputs[0])
    tree.links.new(layers.outputs["IndexMA"], output.inputs[1])
    composite = tree.nodes.new("CompositorNodeComposite")
    tree.links.new(layers.outputs["Image"], composite.inputs[0])
    scene.render.filepath = os.path.join(scratch, "unused")


def add_world(scene):
    world = bpy.data.worlds.new("studio")
    world.use_nodes = True
    background = world.node_tree.nodes["Background"]
    background.inputs["Color"].default_value = (0.06, 0.06, 0.06, 1.0)
    background.inputs["Strength"].default_value = 1.0
    scene.world = world


def add_lights(scene, centre, height, forward):
    """Key, fill and rim area lights around the subject (large: soft shadows)."""
    base = math.atan2(forward[1], forward[0])
    distance = 1.8 * height
    for name, azimuth, elevation, size, power in (
        ("key", 40.0, 40.0, 0.8, 1.0), ("fill", -70.0, 15.0, 1.2, 0.45), ("rim", 170.0, 50.0, 0.8, 0.6)
    ):
        a, e = base + math.radians(azimuth), math.radians(elevation)
        direction = np.array([math.cos(a) * math.cos(e), math.sin(a) * math.cos(e), math.sin(e)])
        light = bpy.data.lights.new(name, "AREA")
        light.shape = "DISK"
        light.size = size * height
        light.energy = power * 11.0 * distance ** 2
        obj = bpy.data.objects.new(name, light)
        scene.collection.objects.link(obj)
        obj.matrix_world = to_matrix(look_at(centre + distance * direction, centre))


def look_at(eye, target, up=(0.0, 0.0, 1.0)):
    """Blender object matrix at `eye` whose -Z looks at `target` with +Y towards `up`."""
    forward = np.asarray(target, dtype=np.float64) - eye
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, up)
    if np.linalg.norm(right) < 1e-9:
        right = np.cross(forward, [0.0, 1.0, 0.0])
    right /= np.linalg.norm(right)
    camera_up = np.cross(right, forward)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = right, camera_up, -forward, eye
    return m


class Camera:
    def __init__(self, name, res, focal, matrix):
        self.name, self.res, self.focal, self.matrix = name, res, focal, matrix
        # OpenCV: x right, y down, z forward = Blender's camera axes with y and z negated.
        self.R = np.diag([1.0, -1.0, -1.0]) @ matrix[:3, :3].T
        self.t = -self.R @ matrix[:3, 3]

    def project(self, points):
        x = points @ self.R.T + self.t
        return self.focal * x[:, :2] / x[:, 2:3] + self.res / 2.0, x[:, 2]

    def entry(self):
        c = self.res / 2.0
        return {"name": self.name, "width": self.res, "height": self.res,
                "K": [[self.focal, 0.0, c], [0.0, self.focal, c], [0.0, 0.0, 1.0]],
                "R": self.R.tolist(), "t": self.t.tolist()}


def camera_ring(points, views, res, forward):
    """Cameras on a horizontal ring at chest height around the subject, looking at the centre of
    its motion's bounds, far enough that every frame's surface lies inside every image."""
    lo, hi = points.min(axis=0), points.max(axis=0)
    centre = (lo + hi) / 2.0
    radius = float(np.linalg.norm(points - centre, axis=1).max())
    half = math.radians(FIELD_OF_VIEW_DEGREES) / 2.0
    focal = res / 2.0 / math.tan(half)
    eye_height = lo[2] + 0.72 * (hi[2] - lo[2])
    base = math.atan2(forward[1], forward[0])
    distance = 1.08 * radius / math.sin(half)
    for _ in range(40):
        ring = math.sqrt(max(distance ** 2 - (eye_height - centre[2]) ** 2, 1e-6))
        cameras = []
        for i in range(views):
            a = base + 2.0 * math.pi * i / views
            eye = np.array([centre[0] + ring * math.cos(a), centre[1] + ring * math.sin(a), eye_height])
            cameras.append(Camera(f"cam{i:02d}", res, focal, look_at(eye, centre)))
        if all(inside(c, points) for c in cameras):
            return cameras, centre
        distance *= 1.05
    raise CaptureError("could not fit the subject into the cameras")


def inside(camera, points, margin=1.0):
    pixels, depth = camera.project(points)
    return bool((depth > 0).all() and (pixels > margin).all() and (pixels < camera.res - margin).all())


def add_camera_objects(scene, cameras):
    objects = []
    for camera in cameras:
        data = bpy.data.cameras.new(camera.name)
        data.sensor_fit = "HORIZONTAL"
        data.sensor_width = 36.0
        data.lens = 18.0 / math.tan(math.radians(FIELD_OF_VIEW_DEGREES) / 2.0)
        data.clip_start, data.clip_end = 0.01, 1000.0
        obj = bpy.data.objects.new(camera.name, data)
        scene.collection.objects.link(obj)
        obj.matrix_world = to_matrix(camera.matrix)
        objects.append(obj)
    return objects


def read_exr(path, res):
    image = bpy.data.images.load(path, check_existing=False)
    pixels = np.empty(res * res * 4, dtype=np.float32)
    image.pixels.foreach_get(pixels)
    bpy.data.images.remove(image)
    os.remove(path)
    return pixels.reshape(res, res, 4)[::-1]  # Blender's rows run bottom-up


def compose(rgba, index, background):
    """RGB over the background grey (linear, premultiplied), the mask (alpha > 0.5) and the
    parsing labels (the material index of the first sample, filled in where the mask says
    foreground but that sample missed)."""
    alpha = rgba[..., 3:4].astype(np.float64)
    linear = rgba[..., :3] + srgb_to_linear(np.array(background) / 255.0) * (1.0 - alpha)
    rgb = np.round(linear_to_srgb(linear) * 255.0).astype(np.uint8)
    mask = alpha[..., 0] > 0.5
    labels = np.where(mask, np.rint(index).astype(np.int64), 0)
    for _ in range(8):
        holes = mask & (labels == 0)
        if not holes.any():
            break
        padded = np.pad(labels, 1)
        neighbours = np.stack([padded[:-2, 1:-1], padded[2:, 1:-1], padded[1:-1, :-2], padded[1:-1, 2:]])
        labels = np.where(holes, neighbours.max(axis=0), labels)
    labels[mask & (labels == 0)] = SKIN
    return rgb, (mask * 255).astype(np.uint8), labels.astype(np.uint8)


def render_all(scene, args, cameras, camera_objects, proxies, positions, out, scratch):
    """Renders every frame from every camera and writes images, masks and parsing maps."""
    for folder in ("images", "masks", "parsing"):
        for camera in cameras:
            os.makedirs(os.path.join(out, folder, camera.name), exist_ok=True)
    total = len(positions) * len(cameras)
    started, cpu_started = time.time(), time.process_time()
    done = 0
    for frame, surface in enumerate(positions):
        start = 0
        for proxy in proxies:
            count = len(proxy.data.vertices)
            set_positions(proxy, surface[start:start + count])
            start += count
        for camera, obj in zip(cameras, camera_objects):
            scene.camera = obj
            with quiet_stdout():
                bpy.ops.render.render(write_still=False)
            rgba = read_exr(os.path.join(scratch, "rgba_0001.exr"), args.res)
            index = read_exr(os.path.join(scratch, "index_0001.exr"), args.res)[..., 0]
            rgb, mask, labels = compose(rgba, index, args.background)
            name = f"{frame:06d}.png"
            write_png(os.path.join(out, "images", camera.name, name), rgb)
            write_png(os.path.join(out, "masks", camera.name, name), mask)
            write_png(os.path.join(out, "parsing", camera.name, name), labels)
            done += 1
        elapsed = time.time() - started
        if frame == 0 or (frame + 1) % 10 == 0 or frame + 1 == len(positions):
            print(f"rendered frame {frame + 1}/{len(positions)}: {elapsed / done:.2f} s per image, "
                  f"{elapsed / done * (total - done):.0f} s to go", flush=True)
    return time.time() - started, time.process_time() - cpu_started, total


# ----------------------------------------------------------------------------------------------
# Vertex colours of the template


def albedo_source(material):
    """What colours a material's surface: ('image', image), ('attribute', name) or ('colour', sRGB)."""
    grey = ("colour", np.array([0.7, 0.7, 0.7]))
    if material is None or not material.use_nodes:
        return grey if material is None else ("colour", linear_to_srgb(list(material.diffuse_color)[:3]))
    shader = next((n for n in material.node_tree.nodes if n.type == "BSDF_PRINCIPLED"), None)
    if shader is None:
        return grey
    socket = shader.inputs["Base Color"]
    for _ in range(8):
        if not socket.is_linked:
            return ("colour", linear_to_srgb(list(socket.default_value)[:3]))
        node = socket.links[0].from_node
        if node.type == "TEX_IMAGE" and node.image is not None:
            return ("image", node.image)
        if node.type == "ATTRIBUTE":
            return ("attribute", node.attribute_name)
        linked = [i for i in node.inputs if i.is_linked]
        if not linked:
            break
        socket = linked[0]
    return grey


def vertex_colours(mesh):
    """sRGB colour of every vertex: its material's texture at its corners' UVs (averaged), its
    colour attribute, or the material's base colour."""
    corners = len(mesh.loops)
    corner_vertex = np.empty(corners, dtype=np.int32)
    mesh.loops.foreach_get("vertex_index", corner_vertex)
    polygon_material = np.empty(len(mesh.polygons), dtype=np.int32)
    mesh.polygons.foreach_get("material_index", polygon_material)
    loop_total = np.empty(len(mesh.polygons), dtype=np.int32)
    mesh.polygons.foreach_get("loop_total", loop_total)
    corner_material = np.repeat(polygon_material, loop_total)
    colour = np.tile([0.7, 0.7, 0.7], (corners, 1))
    uv = None
    if mesh.uv_layers.active is not None:
        uv = np.empty(corners * 2, dtype=np.float32)
        mesh.uv_layers.active.data.foreach_get("uv", uv)
        uv = uv.reshape(-1, 2)
    for m, material in enumerate(mesh.materials or [None]):
        corners_m = corner_material == m
        kind, value = albedo_source(material)
        if kind == "image" and uv is not None:
            w, h = value.size
            pixels = np.empty(w * h * value.channels, dtype=np.float32)
            value.pixels.foreach_get(pixels)  # byte images: the stored (sRGB) values / 255
            pixels = pixels.reshape(h, w, value.channels)[..., :3]
            x = np.clip((uv[corners_m, 0] % 1.0 * w).astype(int), 0, w - 1)
            y = np.clip((uv[corners_m, 1] % 1.0 * h).astype(int), 0, h - 1)
            colour[corners_m] = pixels[y, x]
        elif kind == "attribute" and value in mesh.color_attributes:
            attribute = mesh.color_attributes[value]
            rgba = np.empty(len(attribute.data) * 4, dtype=np.float32)
            attribute.data.foreach_get("color", rgba)
            rgba = linear_to_srgb(rgba.reshape(-1, 4)[:, :3])
            colour[corners_m] = rgba[corner_vertex[corners_m]] if attribute.domain == "POINT" else rgba[corners_m]
        elif kind == "colour":
            colour[corners_m] = value
    total = np.zeros((len(mesh.vertices), 3))
    count = np.zeros(len(mesh.vertices))
    np.add.at(total, corner_vertex, colour)
    np.add.at(count, corner_vertex, 1.0)
    return np.clip(total / np.maximum(count, 1.0)[:, None], 0.0, 1.0)


# ----------------------------------------------------------------------------------------------
# Files


def write_png(path, pixels):
    """8-bit grey (H, W) or RGB (H, W, 3) PNG, unfiltered rows."""
    height, width = pixels.shape[:2]
    colour_type = 0 if pixels.ndim == 2 else 2
    rows = pixels.reshape(height, -1)
    raw = np.concatenate([np.zeros((height, 1), dtype=np.uint8), rows], axis=1).tobytes()

    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    header = struct.pack(">IIBBBBB", width, height, 8, colour_type, 0, 0, 0)
    with open(path, "wb") as f:
        f.write(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IDAT", zlib.compress(raw, 6))
                + chunk(b"IEND", b""))


def write_obj(path, positions, triangles, colours):
    with open(path, "w") as f:
        f.write(f"# {len(positions)} vertices, {len(triangles)} triangles\n")
        for p, c in zip(positions, colours):
            f.write(f"v {p[0]:.9g} {p[1]:.9g} {p[2]:.9g} {c[0]:.6g} {c[1]:.6g} {c[2]:.6g}\n")
        for t in triangles + 1:
            f.write(f"f {t[0]} {t[1]} {t[2]}\n")


def write_ply(path, positions, triangles):
    """Binary little-endian PLY: float positions, triangles as uchar-counted int lists."""
    header = (f"ply\nformat binary_little_endian 1.0\nelement vertex {len(positions)}\n"
              "property float x\nproperty float y\nproperty float z\n"
              f"element face {len(triangles)}\nproperty list uchar int vertex_indices\nend_header\n")
    faces = np.zeros(len(triangles), dtype=[("n", "u1"), ("v", "<i4", (3,))])
    faces["n"], faces["v"] = 3, triangles
    with open(path, "wb") as f:
        f.write(header.encode("ascii"))
        f.write(positions.astype("<f4").tobytes())
        f.write(faces.tobytes())


def write_json(path, value):
    with open(path, "w") as f:
        json.dump(value, f, indent=2)
        f.write("\n")


def ensure_empty_output(out):
    if os.path.exists(out) and (not os.path.isdir(out) or os.listdir(out)):
        raise CaptureError(f"{out}: output folder is not empty; choose a new folder so no capture is overwritten")
    os.makedirs(out, exist_ok=True)


def write_capture(out, args, character, rig, sequence, joints, frames, cameras, weights, labels, colours):
    positions = surfaces(sequence)
    train = list(range(args.train_frames))
    test = list(range(args.train_frames, args.train_frames + args.test_frames))
    splits = {"test": test, "train": train} if test else {"train": train}
    write_json(os.path.join(out, "subject.json"), {
        "format": "vinecs-dataset", "version": 1, "name": character.name, "units": "meters",
        "up": [0.0, 0.0, 1.0], "fps": float(args.fps), "canonical_frame": 0, "splits": splits,
        "background": list(args.background), "parsing_labels": PARSING_LABELS,
    })
    write_json(os.path.join(out, "cameras.json"), {"cameras": [c.entry() for c in cameras]})
    write_json(os.path.join(out, "skeleton.json"), {"joints": joints})
    write_json(os.path.join(out, "motion.json"), {"frames": frames})
    os.makedirs(os.path.join(out, "template"), exist_ok=True)
    write_obj(os.path.join(out, "template", "mesh.obj"), positions[0], sequence.triangles, colours)
    np.save(os.path.join(out, "template", "weights.npy"), weights.astype("<f4"))
    np.save(os.path.join(out, "template", "labels.npy"), labels.astype(np.uint8))
    os.makedirs(os.path.join(out, "gt"), exist_ok=True)
    for f, surface in enumerate(positions):
        write_ply(os.path.join(out, "gt", f"{f:06d}.ply"), surface, sequence.triangles)
    if character.attribution:
        with open(os.path.join(out, "ATTRIBUTION.txt"), "w") as f:
            f.write(character.attribution + "\n")


# ----------------------------------------------------------------------------------------------


def main(argv):
    args = parse_args(argv)
    out = os.path.abspath(args.out)
    ensure_empty_output(out)
    started = time.time()
    scene = reset_scene(args.fps)
    character = load_character(args)
    prepare_rig(character, args.skinning)
    rig = Rig(character.armature, joint_order(character))
    body_weights = skinning_weights(character, rig)
    body_rest = rest_surface(character.body)
    roles = Roles(rig, body_weights, body_rest)
    print(f"{character.name}: {len(body_rest)} vertices, {len(rig)} joints; roles: "
          + ", ".join(f"{n}={r}" for n, r in zip(rig.names, roles.role)))

    skirt, skirt_weights = None, None
    if args.garment == "skirt":
        skirt, skirt_weights = add_skirt(character, rig, roles, body_weights, body_rest, args.quick)
        configure_armature_modifier(next(m for m in skirt.modifiers if m.type == "ARMATURE"), args.skinning)
    count = args.train_frames + args.test_frames
    if args.motion == "random":
        world, displacement = random_motion(rig, roles, args.train_frames, args.test_frames, args.fps,
                                            args.seed, args.twists)
    else:
        world, displacement = motion_from_file(args.motion, args.motion_skeleton, rig, count)
    quats, location = pose_basis(rig, world, displacement)
    first_frame = 1 + (args.preroll if skirt is not None else 0)
    keyframe_motion(character.armature, rig, quats, location, first_frame)

    simulation_started, simulation_cpu = time.time(), time.process_time()
    sequence = simulate(scene, character, skirt, rig, count, first_frame)
    simulation_seconds, simulation_cpu = time.time() - simulation_started, time.process_time() - simulation_cpu
    joints, frames = skeleton_and_motion(rig, sequence.bones)
    distance, angle = joint_error(joints, frames, sequence.bones)
    print(f"forward kinematics against Blender's bones: {distance:.2e} m, {angle:.2e} rad")
    if distance > JOINT_TOLERANCE or angle > 1e-4:
        raise CaptureError(f"the written skeleton and motion miss Blender's bones by {distance:.2e} m / {angle:.2e} rad")

    weights = body_weights if skirt is None else np.concatenate([body_weights, skirt_weights])
    labels = np.full(len(weights), SKIN, dtype=np.uint8)
    labels[len(body_weights):] = CLOTHING
    proxies = [render_proxy(character.body, "body_render", SKIN)]
    if skirt is not None:
        proxies.append(render_proxy(skirt, "skirt_render", CLOTHING))
    for proxy in proxies:
        proxy.matrix_world = to_matrix(np.eye(4))
    positions = surfaces(sequence)
    colours = np.concatenate([vertex_colours(p.data) for p in proxies])
    remove_objects(keep=set(proxies))

    cameras, centre = camera_ring(positions[:, ::max(1, positions.shape[1] // 4000)].reshape(-1, 3),
                                  args.views, args.res, roles.forward)
    camera_objects = add_camera_objects(scene, cameras)
    lo, hi = positions.reshape(-1, 3).min(axis=0), positions.reshape(-1, 3).max(axis=0)
    add_world(scene)
    add_lights(scene, centre, float(hi[2] - lo[2]), roles.forward)
    scratch = tempfile.mkdtemp(prefix="capture-exr-")
    try:
        configure_render(scene, args, scratch)
        render_seconds, render_cpu, images = render_all(scene, args, cameras, camera_objects, proxies, positions, out, scratch)
    finally:
        shutil.rmtree(scratch, ignore_errors=True)

    write_capture(out, args, character, rig, sequence, joints, frames, cameras, weights, labels, colours)
    options = {k: v for k, v in vars(args).items()}
    options["out"] = out
    write_json(os.path.join(out, "generator.json"), {
        "generator": "scripts/blender/make_capture.py",
        "blender": bpy.app.version_string,
        "character": character.source,
        "options": options,
        "vertices": int(positions.shape[1]), "triangles": int(len(sequence.triangles)), "joints": len(rig),
        "skirt_vertices": 0 if skirt is None else int(len(skirt_weights)),
        "joint_error_m": distance, "joint_error_rad": angle,
        # Wall-clock and CPU seconds (all threads); CPU time does not depend on other load.
        "seconds": {"total": time.time() - started, "simulation": simulation_seconds, "render": render_seconds,
                    "per_image": render_seconds / max(images, 1)},
        "cpu_seconds": {"total": time.process_time(), "simulation": simulation_cpu, "render": render_cpu,
                        "per_image": render_cpu / max(images, 1)},
        "images": images,
    })
    print(f"wrote {out} ({character.name}): {len(cameras)} cameras, {args.train_frames} train and "
          f"{args.test_frames} test frames, {positions.shape[1]} vertices, {render_seconds / max(images, 1):.2f} s "
          f"per image, {time.time() - started:.0f} s in all")


if __name__ == "__main__":
    # Blender would report an exception and still exit 0; exit non-zero instead.
    try:
        main(script_arguments())
    except CaptureError as error:
        print(f"error: {error}", file=sys.stderr)
        sys.exit(2)
    except Exception:
        import traceback
        traceback.print_exc()
        sys.exit(1)
