"""Checks a capture against the dataset format's own kinematics and cameras (numpy only).

usage: python3 scripts/blender/check_capture.py CAPTURE [--tolerance 5e-5] [--report-only]
                                                [--mask-fraction 0.98] [--frames-step 1]

1. Skinning: poses template/mesh.obj with linear blend skinning, template/weights.npy and the
   forward kinematics of docs/DATASET.md (local = T(offset [+ root translation]) R(rest) R(pose),
   skinning transform = world(frame) world(canonical)^-1) and compares it vertex by vertex with
   gt/<frame>.ply|obj wherever the gt has the template's vertex count. Garment vertices
   (template/labels.npy == clothing) are reported apart and do not count against the tolerance.
   With LBS captures the error is float round-off; with volume-preserving skinning it is how far
   that deformation lies from LBS with the same weights.
2. Cameras: projects every gt surface with cameras.json and checks that it lies in front of each
   camera, inside its image and on its mask (a pixel of slack at the silhouette), and that the
   centre of its projected bounds lies within 3% of the image size of the mask's.

Exits 1 when a check fails (the skinning check only when not --report-only), 2 on a malformed
capture.
"""

import argparse
import json
import os
import struct
import sys
import zlib

import numpy as np


class Malformed(Exception):
    pass


# ----------------------------------------------------------------------------------------------
# Readers


def read_json(path):
    try:
        with open(path) as f:
            return json.load(f)
    except (OSError, ValueError) as error:
        raise Malformed(f"{path}: {error}")


def read_obj(path):
    positions, faces = [], []
    with open(path) as f:
        for line in f:
            parts = line.split()
            if not parts:
                continue
            if parts[0] == "v":
                positions.append([float(x) for x in parts[1:4]])
            elif parts[0] == "f":
                corners = [int(p.split("/")[0]) for p in parts[1:]]
                corners = [c - 1 if c > 0 else len(positions) + c for c in corners]
                faces += [[corners[0], corners[i], corners[i + 1]] for i in range(1, len(corners) - 1)]
    return np.array(positions, dtype=np.float64), np.array(faces, dtype=np.int64)


PLY_TYPES = {"char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1", "short": "i2", "int16": "i2",
             "ushort": "u2", "uint16": "u2", "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
             "float": "f4", "float32": "f4", "double": "f8", "float64": "f8"}


def read_ply(path):
    """Vertex positions and faces of an ASCII or binary PLY."""
    with open(path, "rb") as f:
        data = f.read()
    end = data.find(b"end_header")
    if not data.startswith(b"ply") or end < 0:
        raise Malformed(f"{path}: not a PLY file")
    body = data[data.index(b"\n", end) + 1:]
    elements, fmt = [], None
    for line in data[:end].decode("ascii").splitlines():
        parts = line.split()
        if not parts:
            continue
        if parts[0] == "format":
            fmt = parts[1]
        elif parts[0] == "element":
            elements.append((parts[1], int(parts[2]), []))
        elif parts[0] == "property":
            elements[-1][2].append(parts[1:])
    if fmt == "ascii":
        return read_ascii_ply(path, body.decode("ascii").split(), elements)
    order = "<" if fmt == "binary_little_endian" else ">"
    positions = faces = None
    offset = 0
    for name, count, properties in elements:
        if all(p[0] != "list" for p in properties):
            dtype = np.dtype([(p[1], order + PLY_TYPES[p[0]]) for p in properties])
            table = np.frombuffer(body, dtype=dtype, count=count, offset=offset)
            offset += dtype.itemsize * count
            if name == "vertex":
                positions = np.stack([table[a].astype(np.float64) for a in "xyz"], axis=1)
            continue
        if len(properties) != 1:
            raise Malformed(f"{path}: element '{name}' mixes lists with other properties")
        _, count_type, index_type, _ = properties[0]
        count_dtype = np.dtype(order + PLY_TYPES[count_type])
        index_dtype = np.dtype(order + PLY_TYPES[index_type])
        rows = []
        for _ in range(count):
            n = int(np.frombuffer(body, count_dtype, 1, offset)[0])
            offset += count_dtype.itemsize
            rows.append(np.frombuffer(body, index_dtype, n, offset))
            offset += index_dtype.itemsize * n
        if name == "face":
            faces = np.array([[r[0], r[i], r[i + 1]] for r in rows for i in range(1, len(r) - 1)], dtype=np.int64)
    if positions is None or faces is None:
        raise Malformed(f"{path}: no vertex or face element")
    return positions, faces


def read_ascii_ply(path, tokens, elements):
    position = 0
    positions = faces = None
    for name, count, properties in elements:
        if all(p[0] != "list" for p in properties):
            width = len(properties)
            table = np.array(tokens[position:position + width * count], dtype=np.float64).reshape(count, width)
            position += width * count
            if name == "vertex":
                names = [p[1] for p in properties]
                positions = table[:, [names.index(a) for a in "xyz"]]
            continue
        rows = []
        for _ in range(count):
            n = int(tokens[position])
            rows.append([int(t) for t in tokens[position + 1:position + 1 + n]])
            position += 1 + n
        if name == "face":
            faces = np.array([[r[0], r[i], r[i + 1]] for r in rows for i in range(1, len(r) - 1)], dtype=np.int64)
    if positions is None or faces is None:
        raise Malformed(f"{path}: no vertex or face element")
    return positions, faces


def read_mesh(path):
    return read_obj(path) if path.endswith(".obj") else read_ply(path)


def read_png(path):
    """8-bit, non-interlaced grey / grey-alpha / RGB / RGBA PNG as (H, W[, C]) uint8."""
    with open(path, "rb") as f:
        data = f.read()
    if data[:8] != b"\x89PNG\r\n\x1a\n":
        raise Malformed(f"{path}: not a PNG file")
    position, compressed, header = 8, [], None
    while position < len(data):
        length, kind = struct.unpack_from(">I4s", data, position)
        chunk = data[position + 8:position + 8 + length]
        if kind == b"IHDR":
            header = struct.unpack(">IIBBBBB", chunk)
        elif kind == b"IDAT":
            compressed.append(chunk)
        elif kind == b"IEND":
            break
        position += 12 + length
    width, height, depth, colour_type, _, _, interlace = header
    channels = {0: 1, 2: 3, 4: 2, 6: 4}.get(colour_type)
    if depth != 8 or channels is None or interlace:
        raise Malformed(f"{path}: only 8-bit non-interlaced grey/RGB(A) PNGs are read here")
    stride = width * channels
    rows = np.frombuffer(zlib.decompress(b"".join(compressed)), dtype=np.uint8).reshape(height, stride + 1)
    image = np.zeros((height, stride), dtype=np.uint8)
    previous = np.zeros(stride, dtype=np.int64)
    for y in range(height):
        kind, line = rows[y, 0], rows[y, 1:].astype(np.int64)
        if kind == 0:
            current = line
        elif kind == 1:
            current = np.cumsum(line.reshape(width, channels), axis=0).ravel() % 256
        elif kind == 2:
            current = (line + previous) % 256
        else:
            current = unfilter_sequential(kind, line, previous, channels)
        image[y] = current
        previous = current
    return image.reshape(height, width) if channels == 1 else image.reshape(height, width, channels)


def unfilter_sequential(kind, line, previous, bpp):
    """PNG's Average (3) and Paeth (4) filters, which depend on the pixel just decoded."""
    current = np.zeros_like(line)
    for i in range(len(line)):
        left = current[i - bpp] if i >= bpp else 0
        up = previous[i]
        if kind == 3:
            current[i] = (line[i] + (left + up) // 2) % 256
            continue
        corner = previous[i - bpp] if i >= bpp else 0
        p = left + up - corner
        pa, pb, pc = abs(p - left), abs(p - up), abs(p - corner)
        predictor = left if pa <= pb and pa <= pc else up if pb <= pc else corner
        current[i] = (line[i] + predictor) % 256
    return current


# ----------------------------------------------------------------------------------------------
# Kinematics: written again from the format's description rather than imported from
# make_capture.py, so that a mistake there cannot pass its own check.


def matrix_from_quat(q):
    x, y, z, w = np.asarray(q, dtype=np.float64) / np.linalg.norm(q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def matrix_from_axis_angle(v):
    v = np.asarray(v, dtype=np.float64)
    angle = np.linalg.norm(v)
    if angle < 1e-12:
        return np.eye(3)
    k = v / angle
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(angle) * kx + (1 - np.cos(angle)) * (kx @ kx)


def forward_kinematics(joints, frame):
    """[J, 4, 4] world transforms of the joints in `frame` (a motion.json entry)."""
    world = np.zeros((len(joints), 4, 4))
    for j, joint in enumerate(joints):
        local = np.eye(4)
        local[:3, :3] = matrix_from_quat(joint.get("rotation", [0, 0, 0, 1])) @ matrix_from_axis_angle(
            frame["rotations"][j])
        local[:3, 3] = joint["offset"]
        if joint["parent"] < 0:
            local[:3, 3] += np.asarray(frame["root_translation"], dtype=np.float64)
            world[j] = local
        else:
            world[j] = world[joint["parent"]] @ local
    return world


def linear_blend_skinning(positions, weights, transforms):
    homogeneous = np.concatenate([positions, np.ones((len(positions), 1))], axis=1)
    blended = np.einsum("vj,jab->vab", weights, transforms[:, :3, :])
    return np.einsum("vab,vb->va", blended, homogeneous)


# ----------------------------------------------------------------------------------------------
# Checks


class Capture:
    def __init__(self, root):
        self.root = root
        self.subject = read_json(os.path.join(root, "subject.json"))
        self.cameras = read_json(os.path.join(root, "cameras.json"))["cameras"]
        self.joints = read_json(os.path.join(root, "skeleton.json"))["joints"]
        self.motion = {f["frame"]: f for f in read_json(os.path.join(root, "motion.json"))["frames"]}
        splits = self.subject["splits"]
        self.frames = sorted(f for split in splits.values() for f in split)
        self.split_of = {f: name for name, split in splits.items() for f in split}
        self.canonical = self.subject["canonical_frame"]
        for f in self.frames:
            if f not in self.motion:
                raise Malformed(f"motion.json: no pose for frame {f} of the splits")
            if len(self.motion[f]["rotations"]) != len(self.joints):
                raise Malformed(f"motion.json: frame {f} has {len(self.motion[f]['rotations'])} rotations "
                                f"for {len(self.joints)} joints")
        for j, joint in enumerate(self.joints):
            if not (joint["parent"] == -1 if j == 0 else 0 <= joint["parent"] < j):
                raise Malformed(f"skeleton.json: joint {j} ('{joint['name']}') is not listed after its parent")

    def path(self, *parts):
        return os.path.join(self.root, *parts)

    def gt_path(self, frame):
        for ext in ("ply", "obj"):
            path = self.path("gt", f"{frame:06d}.{ext}")
            if os.path.exists(path):
                return path
        return None


def check_skinning(capture, tolerance, report_only=False):
    """Largest LBS error (m) over the non-garment vertices of all comparable frames."""
    template, _ = read_obj(capture.path("template", "mesh.obj"))
    weights = np.load(capture.path("template", "weights.npy"))
    if weights.shape != (len(template), len(capture.joints)):
        raise Malformed(f"template/weights.npy: shape {weights.shape}, expected "
                        f"({len(template)}, {len(capture.joints)}) (template vertices, joints)")
    if weights.min() < 0 or np.abs(weights.sum(axis=1) - 1).max() > 1e-3:
        raise Malformed("template/weights.npy: expected non-negative rows summing to 1")
    labels_path = capture.path("template", "labels.npy")
    labels = np.load(labels_path) if os.path.exists(labels_path) else np.ones(len(template), dtype=np.uint8)
    names = capture.subject.get("parsing_labels") or []
    clothing = labels == names.index("clothing") if "clothing" in names else np.zeros(len(template), bool)
    canonical = forward_kinematics(capture.joints, capture.motion[capture.canonical])
    rest = {"frame": -1, "root_translation": [0, 0, 0], "rotations": [[0, 0, 0]] * len(capture.joints)}
    rest_gap = np.abs(canonical - forward_kinematics(capture.joints, rest)).max()
    print(f"skinning: {len(template)} template vertices ({int(clothing.sum())} garment), {len(capture.joints)} joints; "
          f"canonical frame {capture.canonical} is {'the' if rest_gap < 1e-6 else 'NOT the'} rest pose "
          f"(|G_c - G_rest| = {rest_gap:.1e})")
    inverse = np.linalg.inv(canonical)
    worst, worst_garment, compared = 0.0, 0.0, 0
    for frame in capture.frames:
        path = capture.gt_path(frame)
        if path is None:
            print(f"  frame {frame:06d}: no gt surface")
            continue
        gt, _ = read_mesh(path)
        if len(gt) != len(template):
            print(f"  frame {frame:06d}: gt has {len(gt)} vertices, not the template's {len(template)}; not compared")
            continue
        posed = linear_blend_skinning(template, weights, forward_kinematics(capture.joints, capture.motion[frame]) @ inverse)
        error = np.linalg.norm(posed - gt, axis=1)
        body = error[~clothing]
        line = (f"  frame {frame:06d} ({capture.split_of[frame]}): body max {body.max():.2e} m, "
                f"mean {body.mean():.2e} m")
        if clothing.any():
            line += f"; garment max {error[clothing].max():.2e} m, mean {error[clothing].mean():.2e} m"
            worst_garment = max(worst_garment, float(error[clothing].max()))
        print(line)
        worst = max(worst, float(body.max()))
        compared += 1
    verdict = "report only, " if report_only else ""
    verdict += "within" if worst <= tolerance else "above"
    print(f"skinning: {compared} frames compared; body max error {worst:.3e} m ({verdict} tolerance {tolerance:g} m)"
          + (f"; garment max deviation from LBS {worst_garment:.3e} m" if clothing.any() else ""))
    return compared > 0 and worst <= tolerance


def check_cameras(capture, mask_fraction, frames_step):
    """Every gt surface projects in front of every camera, inside its image and onto its mask."""
    ok = True
    frames = capture.frames[::frames_step]
    for camera in capture.cameras:
        K, R, t = (np.asarray(camera[k], dtype=np.float64) for k in ("K", "R", "t"))
        width, height = camera["width"], camera["height"]
        worst_fraction, worst_centroid, outside = 1.0, 0.0, 0
        for frame in frames:
            path = capture.gt_path(frame)
            if path is None:
                continue
            positions, _ = read_mesh(path)
            x = positions @ R.T + t
            if (x[:, 2] <= 0).any():
                outside += int((x[:, 2] <= 0).sum())
                continue
            pixels = (x[:, :2] / x[:, 2:3]) @ K[:2, :2].T + K[:2, 2]
            inside = (pixels[:, 0] >= 0) & (pixels[:, 0] < width) & (pixels[:, 1] >= 0) & (pixels[:, 1] < height)
            outside += int((~inside).sum())
            mask = read_png(capture.path("masks", camera["name"], f"{frame:06d}.png"))
            if mask.shape != (height, width):
                raise Malformed(f"masks/{camera['name']}/{frame:06d}.png: {mask.shape}, expected ({height}, {width})")
            foreground = mask > 127
            padded = np.pad(foreground, 1)
            slack = np.zeros_like(foreground)
            for dy in range(3):
                for dx in range(3):
                    slack |= padded[dy:dy + height, dx:dx + width]
            column = np.clip(pixels[inside, 0].astype(int), 0, width - 1)
            row = np.clip(pixels[inside, 1].astype(int), 0, height - 1)
            fraction = float(slack[row, column].mean()) if inside.any() else 0.0
            worst_fraction = min(worst_fraction, fraction)
            ys, xs = np.nonzero(foreground)
            if len(xs) and inside.any():
                # Bounding-box centres: unlike centroids, not biased by where the mesh is dense.
                box = np.array([xs.min() + xs.max() + 1, ys.min() + ys.max() + 1]) / 2.0
                projected = (pixels[inside].min(axis=0) + pixels[inside].max(axis=0)) / 2.0
                worst_centroid = max(worst_centroid, float(np.linalg.norm(projected - box)) / max(width, height))
            else:
                worst_centroid = 1.0
        good = outside == 0 and worst_fraction >= mask_fraction and worst_centroid < 0.03
        ok &= good
        print(f"camera {camera['name']}: {len(frames)} frames, {outside} vertices behind or outside the image, "
              f"worst fraction on the mask {worst_fraction:.4f}, worst centre gap {worst_centroid:.3f} of the image"
              f" {'ok' if good else 'FAILED'}")
    return ok


def check_files(capture):
    """The files the splits need: an image, mask and parsing map per camera and frame, a gt per frame."""
    missing = []
    for frame in capture.frames:
        if capture.gt_path(frame) is None:
            missing.append(f"gt/{frame:06d}.ply")
        for camera in capture.cameras:
            for folder in ("images", "masks", "parsing"):
                if not os.path.exists(capture.path(folder, camera["name"], f"{frame:06d}.png")):
                    missing.append(f"{folder}/{camera['name']}/{frame:06d}.png")
    for name in missing[:10]:
        print(f"missing: {name}")
    print(f"files: {len(capture.frames)} frames x {len(capture.cameras)} cameras, {len(missing)} files missing")
    return not missing


def main(argv):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("capture")
    p.add_argument("--tolerance", type=float, default=5e-5,
                   help="largest LBS error (m) of non-garment vertices before the check fails")
    p.add_argument("--report-only", action="store_true", help="report the skinning error, never fail on it")
    p.add_argument("--mask-fraction", type=float, default=0.98,
                   help="least fraction of projected vertices on the mask (1 px slack) per camera and frame")
    p.add_argument("--frames-step", type=int, default=1, help="check the cameras on every n-th frame")
    args = p.parse_args(argv)
    try:
        capture = Capture(args.capture)
        files_ok = check_files(capture)
        skinning_ok = check_skinning(capture, args.tolerance, args.report_only)
        cameras_ok = check_cameras(capture, args.mask_fraction, max(1, args.frames_step))
    except Malformed as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    ok = files_ok and cameras_ok and (skinning_ok or args.report_only)
    print("capture check " + ("passed" if ok else "FAILED"))
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
