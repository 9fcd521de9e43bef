#!/usr/bin/env python3
"""Feeds bad inputs to `train`, `eval`, `export` and `animate` and sorts what each command did.

Not part of CI (about five minutes): run it after touching a reader, a command's checks or the
order in which a command validates and writes.

    python3 scripts/probe_bad_input.py [--bin target/release] [--out probe-report] [--only NAME]

Every probe copies a small generated capture (4 views, 96 px, 9 frames) together with a run
trained on it and its export, damages one thing, runs one command under `timeout` and a 12 GiB
address-space limit, and gets one verdict:

- `clear`: refused, exit code 1 or 2, and the output names what the probe expects (the file,
  the field or the flag); for probes that expect a warning, refusing this way is fine too;
- `warned` / `ok`: ran to the end and printed the expected warning / was expected to run;
- `vague`: refused without naming the expected file or field;
- `accepted`: exit 0 where the input must be refused, or no warning where one is expected;
- `panic`, `abort` (killed by a signal, an allocation failure), `hang` (ran past the limit);
- `wrote`: refused, but only after it had written into its output folder (a retry is refused
  and `--resume` fails), or it rewrote the report it refused to replace;
- `memory`: peak resident memory over 1 GiB on an input that must be refused cheaply.

The report (`probes.md`, a table and the count per verdict) goes to --out. Only the standard
library is used, so any Python 3.9+ runs it; the commands come from --bin (build them with
`cargo build --release --workspace` first).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import signal
import struct
import subprocess
import sys
import tempfile
import time
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

GOOD = ("clear", "warned", "ok")
ADDRESS_SPACE = 12 << 30
MEMORY_LIMIT_KIB = 1 << 20
TIMEOUT_S = 60
FAST_CONFIG = """vertices = 300
checkpoint_every = 1
[skinning]
iterations = 2
[albedo]
iterations = 2
[shadow]
iterations = 2
[refinement]
iterations = 2
[scan_skinning]
iterations = 2
"""


# ---------------------------------------------------------------------------------------------
# Small writers of the formats the probes damage (stdlib only)
# ---------------------------------------------------------------------------------------------


def png(width: int, height: int, channels: int, value: int = 0, bit_depth: int = 8, body: bytes | None = None) -> bytes:
    """A PNG of one value everywhere (colour type from the channel count)."""
    colour_type = {1: 0, 2: 4, 3: 2, 4: 6}[channels]
    sample = value.to_bytes(bit_depth // 8, "big")
    row = b"\x00" + sample * (channels * width)
    raw = body if body is not None else row * height

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    header = struct.pack(">IIBBBBB", width, height, bit_depth, colour_type, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IDAT", zlib.compress(raw)) + chunk(b"IEND", b"")


def npy(shape: tuple[int, ...], values: list[float] | None = None, descr: str = "<f4", fill: float = 0.0) -> bytes:
    """An .npy file (format 1.0); `values` row-major, or `fill` everywhere."""
    header = "{'descr': '%s', 'fortran_order': False, 'shape': (%s), }" % (
        descr,
        ", ".join(str(s) for s in shape) + ("," if len(shape) == 1 else ""),
    )
    header += " " * ((64 - (10 + len(header) + 1) % 64) % 64) + "\n"
    count = 1
    for s in shape:
        count *= s
    if values is None:
        values = [fill] * count if count < 10_000_000 else []
    code = {"<f4": "f", "<f8": "d"}[descr]
    return b"\x93NUMPY\x01\x00" + struct.pack("<H", len(header)) + header.encode() + struct.pack(f"<{len(values)}{code}", *values)


def read_npy(path: Path) -> tuple[tuple[int, ...], list[float]]:
    data = path.read_bytes()
    length = struct.unpack("<H", data[8:10])[0]
    header = data[10 : 10 + length].decode()
    shape = tuple(int(s) for s in header.split("(")[1].split(")")[0].split(",") if s.strip())
    body = data[10 + length :]
    return shape, list(struct.unpack(f"<{len(body) // 4}f", body))


def ply(vertices: list[tuple[float, float, float]], faces: list[tuple[int, int, int]], vertex_count: int | None = None) -> bytes:
    """A binary little-endian PLY (float positions, int face indices)."""
    header = (
        "ply\nformat binary_little_endian 1.0\n"
        f"element vertex {vertex_count if vertex_count is not None else len(vertices)}\n"
        "property float x\nproperty float y\nproperty float z\n"
        f"element face {len(faces)}\nproperty list uchar int vertex_indices\nend_header\n"
    )
    body = b"".join(struct.pack("<fff", *v) for v in vertices)
    body += b"".join(struct.pack("<Biii", 3, *f) for f in faces)
    return header.encode() + body


def read_obj(path: Path) -> tuple[list[str], list[str]]:
    lines = path.read_text().splitlines()
    return [l for l in lines if l.startswith("v ")], [l for l in lines if l.startswith("f ")]


def tetrahedron() -> tuple[list[tuple[float, float, float]], list[tuple[int, int, int]]]:
    v = [(0.0, 0.0, 0.5), (0.3, 0.0, 0.5), (0.0, 0.3, 0.5), (0.0, 0.0, 0.9)]
    return v, [(0, 2, 1), (0, 1, 3), (1, 2, 3), (0, 3, 2)]


# ---------------------------------------------------------------------------------------------
# Probes
# ---------------------------------------------------------------------------------------------


@dataclass
class Probe:
    name: str
    cls: str
    expect: str  # "error", "warn" or "ok"
    needles: list[str]
    damage: Callable[[Path], list[str]]  # damages the workspace, returns the command line
    check: Callable[[Path, int, str], tuple[str, str] | None] | None = None
    memory_bound: bool = True


@dataclass
class Context:
    bins: Path
    probes: list[Probe] = field(default_factory=list)

    def train(self, *extra: str, out: str = "new-run", config: str = "fast.toml") -> list[str]:
        args = [str(self.bins / "train"), "--data", "capture", "--out", out]
        if config:
            args += ["--config", config]
        return args + list(extra)

    def eval(self, *extra: str) -> list[str]:
        return [str(self.bins / "eval"), "--run", "run", "--no-resolutions", *extra]

    def export(self, *extra: str) -> list[str]:
        return [str(self.bins / "export"), "--run", "run", "--out", "new-export", *extra]

    def animate(self, motion: str = "capture/motion.json") -> list[str]:
        return [str(self.bins / "animate"), "--export", "export", "--motion", motion, "--out", "new-animation"]


def edit_json(path: Path, change: Callable[[dict], None]) -> None:
    value = json.loads(path.read_text())
    change(value)
    path.write_text(json.dumps(value))


def register(ctx: Context) -> None:
    probes = ctx.probes

    def add(name: str, cls: str, expect: str, needles: list[str], damage, check=None, memory_bound=True):
        probes.append(Probe(name, cls, expect, needles, damage, check, memory_bound))

    def json_probe(name: str, file: str, change: Callable[[dict], None], needles: list[str], cls="4", expect="error", command=None):
        def damage(ws: Path) -> list[str]:
            edit_json(ws / "capture" / file, change)
            return command() if command else ctx.train()

        add(name, cls, expect, [file, *needles], damage)

    def file_probe(name: str, rel: str, content: bytes | None, needles: list[str], cls="4", expect="error", command=None):
        def damage(ws: Path) -> list[str]:
            path = ws / rel
            if content is None:
                if path.is_dir():
                    shutil.rmtree(path)
                else:
                    path.unlink()
            else:
                path.parent.mkdir(parents=True, exist_ok=True)
                path.write_bytes(content)
            return command() if command else ctx.train()

        add(name, cls, expect, needles, damage)

    def config_probe(name: str, text: str, needles: list[str], cls="3", expect="error"):
        def damage(ws: Path) -> list[str]:
            (ws / "probe.toml").write_text(FAST_CONFIG + "\n" + text if not text.startswith("!") else text[1:])
            return ctx.train(config="probe.toml")

        add(name, cls, expect, needles, damage)

    # --- capture JSON files -------------------------------------------------------------------
    for file in ("subject.json", "cameras.json", "skeleton.json", "motion.json"):
        file_probe(f"{file} missing", f"capture/{file}", None, [file])
        file_probe(f"{file} cut in half", f"capture/{file}", b'{"format": "vin', [file])
        file_probe(f"{file} not UTF-8", f"capture/{file}", b"\xff\xfe{\x00}", [file])
        json_probe(f"{file} unknown field", file, lambda v: v.__setitem__("colour_space", "srgb"), ["colour_space"])

    subject = "subject.json"
    json_probe("format misnamed", subject, lambda v: v.__setitem__("format", "vinecs"), ["format"])
    json_probe("version 2", subject, lambda v: v.__setitem__("version", 2), ["version"])
    json_probe("units centimetres", subject, lambda v: v.__setitem__("units", "centimeters"), ["units"])
    json_probe("up is zero", subject, lambda v: v.__setitem__("up", [0, 0, 0]), ["up"])
    json_probe("fps negative", subject, lambda v: v.__setitem__("fps", -24), ["fps"])
    json_probe("fps beyond f32", subject, lambda v: v.__setitem__("fps", 1e300), ["fps"])
    json_probe("train split empty", subject, lambda v: v["splits"].__setitem__("train", []), ["splits"])
    json_probe("frame in both splits", subject, lambda v: v["splits"]["test"].append(0), ["splits"])
    json_probe("test frame not in motion", subject, lambda v: v["splits"]["test"].append(999), ["999"])
    json_probe("frame twice in a split", subject, lambda v: v["splits"]["train"].append(1), ["splits"])
    json_probe("validation split", subject, lambda v: v["splits"].__setitem__("val", [1]), ["val"])
    json_probe("canonical frame not in motion", subject, lambda v: v.__setitem__("canonical_frame", 500), ["canonical_frame"])
    json_probe("canonical frame negative", subject, lambda v: v.__setitem__("canonical_frame", -1), ["canonical_frame"])
    json_probe("parsing labels missing", subject, lambda v: v.pop("parsing_labels"), ["parsing_labels"])
    json_probe("background out of range", subject, lambda v: v.__setitem__("background", [300, 0, 0]), ["background"])

    def no_masks_no_background(ws: Path) -> list[str]:
        shutil.rmtree(ws / "capture" / "masks")
        edit_json(ws / "capture" / subject, lambda v: v.pop("background"))
        return ctx.train()

    add("no masks and no background", "4", "error", ["background"], no_masks_no_background)

    cams = "cameras.json"
    cam0 = lambda v: v["cameras"][0]  # noqa: E731
    json_probe("camera names repeat", cams, lambda v: cam0(v).__setitem__("name", v["cameras"][1]["name"]), ["name"])
    json_probe("camera name escapes", cams, lambda v: cam0(v).__setitem__("name", "../cam00"), ["name"])
    json_probe("width zero", cams, lambda v: cam0(v).__setitem__("width", 0), ["width"])
    json_probe("height beyond u32", cams, lambda v: cam0(v).__setitem__("height", 10**12), ["height"])
    json_probe("focal negative", cams, lambda v: cam0(v)["K"][0].__setitem__(0, -100.0), ["K"])
    json_probe("K last row", cams, lambda v: cam0(v)["K"].__setitem__(2, [0, 1, 1]), ["K"])
    json_probe("K 2 x 3", cams, lambda v: cam0(v).__setitem__("K", cam0(v)["K"][:2]), ["K"])
    json_probe("R scaled", cams, lambda v: cam0(v).__setitem__("R", [[2 * x for x in r] for r in cam0(v)["R"]]), ["R"])
    json_probe("R reflection", cams, lambda v: cam0(v).__setitem__("R", [[-x for x in r] for r in cam0(v)["R"]]), ["R"])
    json_probe("t beyond f32", cams, lambda v: cam0(v)["t"].__setitem__(0, 1e300), ["t"])
    json_probe("t a string", cams, lambda v: cam0(v).__setitem__("t", "0 0 1"), ["t"])
    json_probe("distortion of 3", cams, lambda v: cam0(v).__setitem__("distortion", [0.1, 0, 0]), ["distortion"])
    json_probe("distortion beyond f32", cams, lambda v: cam0(v).__setitem__("distortion", [1e300, 0, 0, 0, 0]), ["distortion"])
    json_probe("no cameras", cams, lambda v: v.__setitem__("cameras", []), ["cameras"])
    json_probe(
        "principal point far outside",
        cams,
        lambda v: cam0(v)["K"][0].__setitem__(2, 50.0 * cam0(v)["width"]),
        ["cam00"],
        expect="warn",
    )

    def look_away(v: dict) -> None:
        c = cam0(v)  # 180 degrees about its own y axis: the same centre, looking the other way
        c["R"] = [[-x for x in c["R"][0]], c["R"][1], [-x for x in c["R"][2]]]
        c["t"] = [-c["t"][0], c["t"][1], -c["t"][2]]

    json_probe("camera looks away", cams, look_away, ["cam00"], expect="warn")

    def images_folder_missing(ws: Path) -> list[str]:
        shutil.rmtree(ws / "capture" / "images" / "cam01")
        return ctx.train()

    add("a camera without images", "4", "error", ["cam01"], images_folder_missing)

    def extra_images_folder(ws: Path) -> list[str]:
        shutil.copytree(ws / "capture" / "images" / "cam01", ws / "capture" / "images" / "cam99")
        return ctx.train()

    add("an images folder that is no camera", "4", "error", ["cam99"], extra_images_folder)

    skel = "skeleton.json"
    joints = lambda v: v["joints"]  # noqa: E731
    json_probe("two roots", skel, lambda v: joints(v)[3].__setitem__("parent", -1), ["parent"])
    json_probe("parent after child", skel, lambda v: joints(v)[2].__setitem__("parent", 10), ["parent"])
    json_probe("parent out of range", skel, lambda v: joints(v)[2].__setitem__("parent", 99), ["parent"])
    json_probe("joint names repeat", skel, lambda v: joints(v)[2].__setitem__("name", joints(v)[1]["name"]), ["name"])
    json_probe("rest quaternion not unit", skel, lambda v: joints(v)[1].__setitem__("rotation", [0, 0, 0, 2]), ["rotation"])
    json_probe("rest quaternion of 3", skel, lambda v: joints(v)[1].__setitem__("rotation", [0, 0, 1]), ["rotation"])
    json_probe("offset beyond f32", skel, lambda v: joints(v)[1]["offset"].__setitem__(0, 1e300), ["offset"])
    json_probe("no joints", skel, lambda v: v.__setitem__("joints", []), ["joints"])

    motion = "motion.json"
    frames = lambda v: v["frames"]  # noqa: E731
    json_probe("a frame with a joint missing", motion, lambda v: frames(v)[1]["rotations"].pop(), ["rotations"])
    json_probe("a frame twice", motion, lambda v: frames(v).append(frames(v)[1]), ["frame"])
    json_probe("rotation beyond f32", motion, lambda v: frames(v)[1]["rotations"][2].__setitem__(0, 1e300), ["rotations"])
    json_probe("rotation of 2", motion, lambda v: frames(v)[1]["rotations"].__setitem__(2, [0.1, 0.2]), ["rotations"])
    json_probe("root translation missing", motion, lambda v: frames(v)[1].pop("root_translation"), ["root_translation"])
    json_probe("frame negative", motion, lambda v: frames(v)[1].__setitem__("frame", -1), ["frame"])
    json_probe("frame beyond six digits", motion, lambda v: frames(v)[1].__setitem__("frame", 2**40), ["frame"])
    json_probe("no frames", motion, lambda v: v.__setitem__("frames", []), ["frames"])
    json_probe(
        "root translation of a kilometre",
        motion,
        lambda v: frames(v)[1].__setitem__("root_translation", [1000.0, 0, 0]),
        ["motion.json", "frame 1"],
        expect="warn",
    )

    # --- images, masks, parsing ---------------------------------------------------------------
    image = "capture/images/cam00/000001.png"
    mask = "capture/masks/cam00/000001.png"
    # Labels are voted in the canonical frame (0), the only parsing maps prepare reads.
    parsing = "capture/parsing/cam00/000000.png"
    file_probe("an image missing", image, None, ["000001.png"])
    file_probe("an image of another size", image, png(50, 50, 3), ["000001.png"])
    file_probe("an image of 16 bits", image, png(96, 96, 3, bit_depth=16), ["000001.png"])
    file_probe("an image in grey", image, png(96, 96, 1), ["000001.png"])
    file_probe("an image with alpha", image, png(96, 96, 4), ["000001.png"])
    file_probe("an image cut short", image, png(96, 96, 3)[:60], ["000001.png"])
    file_probe("an image of zero bytes", image, b"", ["000001.png"])
    file_probe("an image that is text", image, b"not a png\n", ["000001.png"])
    file_probe("an image claiming 100000^2 pixels", image, png(100_000, 100_000, 3, body=b"\x00" * 16), ["000001.png"])
    file_probe("a mask missing", mask, None, ["000001.png"])
    file_probe("a mask of another size", mask, png(50, 50, 1), ["000001.png"])
    file_probe("a mask in colour", mask, png(96, 96, 3), ["000001.png"])
    file_probe("a mask of 16 bits", mask, png(96, 96, 1, bit_depth=16), ["000001.png"])
    file_probe("a mask claiming 100000^2 pixels", mask, png(100_000, 100_000, 1, body=b"\x00" * 16), ["000001.png"])
    file_probe("an empty mask in one frame", mask, png(96, 96, 1, 0), ["no foreground pixel", "000001.png"], cls="1", expect="warn")
    file_probe("a full mask in one frame", mask, png(96, 96, 1, 255), ["no background pixel", "000001.png"], cls="4", expect="warn")

    def all_masks(value: int):
        def damage(ws: Path) -> list[str]:
            for path in (ws / "capture" / "masks").rglob("*.png"):
                path.write_bytes(png(96, 96, 1, value))
            return ctx.train()

        return damage

    add("every mask empty", "1", "error", ["mask"], all_masks(0))

    def one_camera_empty(ws: Path) -> list[str]:
        for path in (ws / "capture" / "masks" / "cam02").glob("*.png"):
            path.write_bytes(png(96, 96, 1, 0))
        return ctx.train()

    add("one camera's masks all empty", "1", "warn", ["cam02"], one_camera_empty)
    file_probe("a parsing label out of range", parsing, png(96, 96, 1, 7), ["000000.png", "label"])
    file_probe("a parsing map missing", parsing, None, ["000000.png"])
    file_probe("a parsing map of another size", parsing, png(50, 50, 1), ["000000.png"])

    # --- template -------------------------------------------------------------------------------
    mesh = "capture/template/mesh.obj"

    def obj_probe(name: str, change: Callable[[list[str], list[str]], str], needles=("mesh.obj",), expect="error", cls="4"):
        def damage(ws: Path) -> list[str]:
            path = ws / mesh
            v, f = read_obj(path)
            path.write_text(change(v, f))
            return ctx.train()

        add(name, cls, expect, list(needles), damage)

    join = "\n".join
    obj_probe("template without faces", lambda v, f: join(v))
    obj_probe("face index past the end", lambda v, f: join(v + f + [f"f 1 2 {len(v) + 5}"]))
    obj_probe("face index zero", lambda v, f: join(v + ["f 0 1 2"] + f))
    obj_probe("negative index before the start", lambda v, f: join(v + f + [f"f -1 -2 -{len(v) + 5}"]))
    obj_probe("a quad", lambda v, f: join(v + f + ["f 1 2 3 4"]))
    obj_probe("a NaN vertex", lambda v, f: join(["v nan 0 0"] + v[1:] + f))
    obj_probe("a vertex beyond f32", lambda v, f: join(["v 1e300 0 0"] + v[1:] + f))
    obj_probe("every face degenerate", lambda v, f: join(v + [f"f {i} {i} {i}" for i in range(1, len(f) + 1)]))
    obj_probe("colour of 255", lambda v, f: join([v[0].rsplit(" ", 3)[0] + " 255 0 0"] + v[1:] + f))
    obj_probe("template in centimetres", lambda v, f: join(
        ["v " + " ".join(str(100 * float(x)) for x in l.split()[1:4]) for l in v] + f
    ), needles=("mesh.obj",), expect="warn")
    obj_probe("a template of one triangle", lambda v, f: join(v[:3] + ["f 1 2 3"]))
    file_probe("template empty", mesh, b"", ["mesh.obj"])
    file_probe("template binary", mesh, bytes(range(256)) * 64, ["mesh.obj"])
    file_probe("template one 200 MB line", mesh, b"v " + b"1" * (200 << 20), ["mesh.obj"])

    # --- initial weights ------------------------------------------------------------------------
    def weights_probe(name: str, content: Callable[[Path], bytes] | None, needles=("w.npy",), cls="4"):
        def damage(ws: Path) -> list[str]:
            if content is not None:
                (ws / "w.npy").write_bytes(content(ws))
            return ctx.train("--initial-weights", "w.npy")

        add(name, cls, "error", list(needles), damage)

    def true_weights(ws: Path) -> tuple[tuple[int, ...], list[float]]:
        return read_npy(ws / "capture" / "template" / "weights.npy")

    def damaged_weights(change: Callable[[tuple[int, ...], list[float]], tuple[tuple[int, ...], list[float]]]):
        return lambda ws: npy(*change(*true_weights(ws)))

    weights_probe("initial weights missing", None)
    weights_probe("initial weights of one joint fewer", damaged_weights(lambda s, w: ((s[0], s[1] - 1), [x for i, x in enumerate(w) if i % s[1] != 0])))
    weights_probe("initial weights of one vertex fewer", damaged_weights(lambda s, w: ((s[0] - 1, s[1]), w[s[1] :])))
    weights_probe("initial weights with NaN", damaged_weights(lambda s, w: (s, [float("nan")] + w[1:])))
    weights_probe("initial weights negative", damaged_weights(lambda s, w: (s, [-1.0] + w[1:])))
    weights_probe("initial weights of zero rows", damaged_weights(lambda s, w: (s, [0.0] * len(w))))
    weights_probe("initial weights in float64", lambda ws: npy(true_weights(ws)[0], true_weights(ws)[1], descr="<f8"))
    weights_probe("initial weights claiming 10^12 rows", lambda ws: npy((10**12, 19), [0.0] * 19))
    weights_probe("initial weights that are text", lambda ws: b"0.1 0.9\n")

    # --- configuration and flags ----------------------------------------------------------------
    config_probe("config unknown field", "learning_rat = 1.0", ["learning_rat"])
    config_probe("config not TOML", "![skinning\niterations = ", ["probe.toml"])
    config_probe("config missing file", "", ["nothing.toml"])
    probes[-1].damage = lambda ws: ctx.train(config="nothing.toml")
    config_probe("hidden 10^9", "[skin_net]\nhidden = 1000000000", ["hidden"])
    config_probe("depth 0", "[skin_net]\ndepth = 0", ["depth"])
    config_probe("depth 100000", "[skin_net]\ndepth = 100000", ["depth"])
    config_probe("frequencies 1000", "[skin_net]\nfrequencies = 1000", ["frequencies"])
    config_probe("learning rate negative", "![skinning]\nlearning_rate = -1.0\n", ["learning_rate"], cls="4")
    config_probe("learning rate NaN", "![skinning]\nlearning_rate = nan\n", ["learning_rate"], cls="4")
    config_probe("decay negative", "![skinning]\ndecay = -0.5\n", ["decay"], cls="4")
    config_probe("vertices 0", "!vertices = 0\n", ["vertices"])
    config_probe("vertices 10^9", "!vertices = 1000000000\n", ["vertices"])
    config_probe("frames per iteration 0", "!frames_per_iteration = 0\n", ["frames_per_iteration"])
    config_probe("views per iteration 0", "!views_per_iteration = 0\n", ["views_per_iteration"])
    config_probe("pixels per view 10^12", "!pixels_per_view = 1000000000000\n", ["pixels_per_view"])
    config_probe("checkpoint every 0", "!checkpoint_every = 0\n", ["checkpoint_every"])
    config_probe("silhouette weight negative", "[losses]\nsilhouette = -1.0", ["silhouette"], cls="4")
    config_probe("silhouette radius NaN", "!silhouette_radius = nan\n", ["silhouette_radius"], cls="4")
    config_probe("hidden as text", "[skin_net]\nhidden = \"wide\"", ["hidden"])
    config_probe("rendering weight 0", "[losses]\nrendering = 0.0", [], cls="1", expect="ok")
    config_probe(
        "every loss weight 0",
        "[losses]\nsilhouette = 0.0\nrendering = 0.0\nlaplacian = 0.0\ngeodesic = 0.0\npart = 0.0",
        ["weight 0"],
        cls="1",
        expect="warn",
    )
    config_probe("laplacian reference unknown", "!laplacian_reference = \"rest\"\n", ["laplacian_reference"])

    def flags(name: str, extra: list[str], needles: list[str], cls="3", out="new-run"):
        add(name, cls, "error", needles, lambda ws: ctx.train(*extra, out=out))

    flags("--data missing", ["--data", "no-such-capture"], ["no-such-capture"])
    probes[-1].damage = lambda ws: [str(ctx.bins / "train"), "--data", "no-such-capture", "--out", "new-run", "--config", "fast.toml"]
    flags("--views 0", ["--views", "0"], ["--views"])
    flags("--views 100", ["--views", "100"], ["--views"])
    flags("--views -1", ["--views", "-1"], ["--views"])
    flags("--key-tolerance 500", ["--key-tolerance", "500"], ["key-tolerance"])
    flags("--key-tolerance NaN", ["--key-tolerance", "nan"], ["key-tolerance"])
    add("--key-tolerance with masks", "4", "warn", ["--key-tolerance", "masks"], lambda ws: ctx.train("--key-tolerance", "40"))
    add("--cache-mib 0", "3", "ok", [], lambda ws: ctx.train("--cache-mib", "0"))
    add("--cache-mib 10^12", "3", "warn", ["--cache-mib"], lambda ws: ctx.train("--cache-mib", "1000000000000"))
    flags("--out an existing run", [], ["run"], cls="6", out="run")
    flags("--resume a folder that is no run", ["--resume"], ["capture"], cls="6", out="capture")

    def scans_without_gt(ws: Path) -> list[str]:
        (ws / "capture" / "gt" / "000002.ply").unlink()
        return ctx.train("--supervision", "scans")

    add("scans without a training frame's gt", "4", "error", ["000002"], scans_without_gt)

    def displacement_export(ws: Path) -> list[str]:
        subprocess.run(ctx.train("--ablation", "displacement", out="displacement-run"), cwd=ws, capture_output=True)
        return [str(ctx.bins / "export"), "--run", "displacement-run", "--out", "new-export"]

    add("export of a displacement run", "6", "error", ["displacement"], displacement_export)

    # --- caches ---------------------------------------------------------------------------------
    def cache_follows(change: Callable[[Path], list[str]]):
        def damage(ws: Path) -> list[str]:
            source = ws / "capture" / "cache" / "distance" / "cam00" / "000001.exr.source"
            ws.joinpath("before.source").write_bytes(source.read_bytes() if source.exists() else b"")
            return change(ws)

        def check(ws: Path, rc: int, output: str):
            before = ws.joinpath("before.source").read_bytes()
            source = ws / "capture" / "cache" / "distance" / "cam00" / "000001.exr.source"
            after = source.read_bytes() if source.exists() else b""
            if rc != 0:
                return None
            if before and after == before:
                return "accepted", "the cached distance transform was reused for changed input"
            return "ok", "recomputed"

        return damage, check

    def older_mask(ws: Path) -> list[str]:
        path = ws / mask
        stat = path.stat()
        path.write_bytes(png(96, 96, 1, 0))
        os.utime(path, (stat.st_atime - 3600, stat.st_mtime - 3600))
        return ctx.train()

    damage, check = cache_follows(older_mask)
    add("mask replaced by an older file", "2", "ok", [], damage, check)

    def keyed_other_tolerance(ws: Path) -> list[str]:
        shutil.rmtree(ws / "capture" / "masks")
        subprocess.run(ctx.train(out="keyed-run"), cwd=ws, capture_output=True)
        ws.joinpath("before.source").write_bytes(
            (ws / "capture" / "cache" / "distance" / "cam00" / "000001.exr.source").read_bytes()
        )
        return ctx.train("--key-tolerance", "80")

    _, check = cache_follows(keyed_other_tolerance)
    add("keying with another tolerance", "2", "ok", [], keyed_other_tolerance, check)

    # --- evaluation inputs ----------------------------------------------------------------------
    def eval_probe(name: str, cls: str, needles: list[str], change: Callable[[Path], None], extra=(), expect="error"):
        def damage(ws: Path) -> list[str]:
            change(ws)
            return ctx.eval(*extra)

        add(name, cls, expect, needles, damage)

    def overwrite_middle(rel: str, length: int = 64):
        def change(ws: Path) -> None:
            path = ws / rel
            data = bytearray(path.read_bytes())
            middle = len(data) // 2
            data[middle : middle + length] = b"\xff" * length
            path.write_bytes(bytes(data))

        return change

    def truncate(rel: str, fraction: float):
        def change(ws: Path) -> None:
            path = ws / rel
            data = path.read_bytes()
            path.write_bytes(data[: int(len(data) * fraction)])

        return change

    def then(change: Callable[[Path], None], command: Callable[[], list[str]]):
        def damage(ws: Path) -> list[str]:
            change(ws)
            return command()

        return damage

    def replace(rel: str, content: bytes | Callable[[Path], bytes] | None):
        def change(ws: Path) -> None:
            path = ws / rel
            if content is None:
                path.unlink()
            else:
                path.write_bytes(content(ws) if callable(content) else content)

        return change

    eval_probe("--run missing", "4", ["no-such-run"], lambda ws: None)
    probes[-1].damage = lambda ws: [str(ctx.bins / "eval"), "--run", "no-such-run"]
    for flag in ("0", "1000000", "-1", "nan", "0.5,x"):
        def resolutions(ws: Path, flag=flag) -> list[str]:
            return [str(ctx.bins / "eval"), "--run", "run", "--resolutions", flag]

        add(f"--resolutions {flag}", "3", "error", ["--resolutions"], resolutions)
    eval_probe("skinning.bpk overwritten in the middle", "5", ["skinning.bpk"], overwrite_middle("run/skinning.bpk"))
    eval_probe("skinning.bpk cut short", "5", ["skinning.bpk"], truncate("run/skinning.bpk", 0.5))
    eval_probe("skinning.bpk of zero bytes", "5", ["skinning.bpk"], replace("run/skinning.bpk", b""))
    eval_probe("skinning.bpk missing", "5", ["skinning.bpk"], replace("run/skinning.bpk", None))
    eval_probe("albedo_net.bpk overwritten in the middle", "5", ["albedo_net.bpk"], overwrite_middle("run/albedo_net.bpk"))

    def run_weights(change: Callable[[tuple[int, ...], list[float]], tuple[tuple[int, ...], list[float]]]):
        def content(ws: Path) -> bytes:
            return npy(*change(*read_npy(ws / "run" / "character" / "weights.npy")))

        return content

    eval_probe("run weights with NaN rows", "5", ["weights.npy"], replace("run/character/weights.npy", run_weights(lambda s, w: (s, [float("nan")] * s[1] + w[s[1] :]))))
    eval_probe("run weights not summing to one", "5", ["weights.npy"], replace("run/character/weights.npy", run_weights(lambda s, w: (s, [2 * x for x in w]))))
    eval_probe("run geodesic with NaN", "5", ["geodesic.npy"], replace("run/character/geodesic.npy", lambda ws: npy(*(lambda s, w: (s, [float("nan")] + w[1:]))(*read_npy(ws / "run" / "character" / "geodesic.npy")))))
    eval_probe("run template garbage", "5", ["template.obj"], replace("run/character/template.obj", b"v 1 2\nf 1 2 3\n"))
    eval_probe("model.json missing", "5", ["model.json"], replace("run/model.json", None))
    eval_probe("model.json wider than its networks", "5", ["skinning.bpk"], lambda ws: edit_json(ws / "run" / "model.json", lambda v: v["skin_net"].__setitem__("hidden", 64)))
    eval_probe("run.json garbage", "5", ["run.json"], replace("run/run.json", b"[1, 2"))
    eval_probe("skeleton changed after training", "2", ["another capture"], lambda ws: edit_json(ws / "capture" / "skeleton.json", lambda v: v["joints"][1]["offset"].__setitem__(0, v["joints"][1]["offset"][0] + 0.05)))

    gt = "capture/gt/000006.ply"
    tet_v, tet_f = tetrahedron()
    eval_probe("gt face index negative", "4", ["000006.ply"], replace(gt, ply(tet_v, [(0, 1, -3)] + tet_f)))
    eval_probe("gt face index past the end", "4", ["000006.ply"], replace(gt, ply(tet_v, [(0, 1, 40)] + tet_f)))
    eval_probe("gt header claiming 10^12 vertices", "3", ["000006.ply"], replace(gt, ply(tet_v, tet_f, vertex_count=10**12)))
    eval_probe("gt NaN vertex", "4", ["000006.ply"], replace(gt, ply([(float("nan"), 0, 0)] + tet_v[1:], tet_f)))
    eval_probe("gt without faces", "4", ["000006.ply"], replace(gt, ply(tet_v, [])))
    eval_probe("gt missing", "4", ["000006"], replace(gt, None), expect="warn")
    eval_probe("gt both PLY and OBJ", "4", ["000006.ply", "000006.obj"], lambda ws: (ws / "capture/gt/000006.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"))

    def sparse_gt(ws: Path) -> None:
        with open(ws / gt, "wb") as file:
            file.truncate(2 << 30)

    eval_probe("gt a 2 GB file of zeros", "3", ["000006.ply"], sparse_gt)
    eval_probe("--weights of another shape", "4", ["w.npy"], replace("w.npy", npy((10, 19), fill=1.0 / 19)), extra=("--weights", "w.npy"))

    def compare_other_capture(ws: Path) -> list[str]:
        other = ws / "other-capture"
        subprocess.run(
            [str(ctx.bins / "make-dataset"), "--out", str(other), "--views", "3", "--res", "64", "--train-frames", "3", "--test-frames", "2", "--seed", "5"],
            capture_output=True,
        )
        subprocess.run(
            [str(ctx.bins / "train"), "--data", str(other), "--out", "other-run", "--config", "fast.toml"], cwd=ws, capture_output=True
        )
        return ctx.eval("--compare", "other-run")

    add("--compare a run of another capture", "4", "error", ["other-run"], compare_other_capture)

    # --- resume ---------------------------------------------------------------------------------
    def resume(change: Callable[[Path], None]):
        def damage(ws: Path) -> list[str]:
            (ws / "run" / "train_summary.json").unlink()  # as if killed before the end
            change(ws)
            return [str(ctx.bins / "train"), "--out", "run", "--resume"]

        return damage

    add("--resume with a damaged checkpoint", "5", "error", ["checkpoint"], resume(overwrite_middle("run/checkpoint/skinning.bpk")))
    add("--resume with state.json garbage", "5", "error", ["state.json"], resume(replace("run/checkpoint/state.json", b"{")))
    add("--resume with losses.csv garbage", "5", "error", ["losses.csv"], resume(replace("run/checkpoint/losses.csv", b"stage,iteration\nx,y,z\n")))

    # --- export and animate ---------------------------------------------------------------------
    add("export of a damaged run", "5", "error", ["skinning.bpk"], then(overwrite_middle("run/skinning.bpk"), ctx.export))

    def motion_file(change: Callable[[dict], None]):
        def damage(ws: Path) -> list[str]:
            edit_json(ws / "capture" / "motion.json", change)
            return ctx.animate()

        return damage

    add("animate a motion of one joint fewer", "4", "error", ["rotations"], motion_file(lambda v: [f["rotations"].pop() for f in v["frames"]]))
    add("animate a rotation beyond f32", "4", "error", ["rotations"], motion_file(lambda v: v["frames"][0]["rotations"][1].__setitem__(0, 1e300)))
    add("animate a motion that is no motion", "4", "error", ["motion.json"], then(replace("capture/motion.json", b"[]"), ctx.animate))
    add("animate a GLB that is garbage", "4", "error", ["clip.glb"], then(replace("clip.glb", b"glTF" + bytes(40)), lambda: ctx.animate("clip.glb")))

    def manifest(change: Callable[[dict], None]):
        def damage(ws: Path) -> list[str]:
            edit_json(ws / "export" / "character.json", change)
            return ctx.animate()

        return damage

    add("animate an export of format version 99", "4", "error", ["character.json", "version"], manifest(lambda v: v.__setitem__("version", 99)))
    add("animate a non-unit rest rotation", "4", "error", ["character.json", "rotation"], manifest(lambda v: v["skeleton"][1].__setitem__("rotation", [0, 0, 0, 3])))
    add("animate without skin_net.onnx", "4", "error", ["skin_net.onnx"], then(replace("export/skin_net.onnx", None), ctx.animate))
    add("animate a garbage skin_net.onnx", "5", "error", ["skin_net.onnx"], then(replace("export/skin_net.onnx", b"\x08\x07garbage"), ctx.animate))
    add("animate a template.ply cut short", "5", "error", ["template.ply"], then(truncate("export/template.ply", 0.5), ctx.animate))


# ---------------------------------------------------------------------------------------------
# Running and judging
# ---------------------------------------------------------------------------------------------


def limit_address_space() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (ADDRESS_SPACE, ADDRESS_SPACE))
    os.setsid()


def run_command(argv: list[str], cwd: Path, log: Path) -> tuple[int | None, int, float]:
    """Runs `argv`; returns (exit code or None on timeout, peak RSS in KiB, seconds)."""
    env = dict(os.environ, NO_COLOR="1", RUST_BACKTRACE="0")
    start = time.time()
    with open(log, "wb") as out:
        child = subprocess.Popen(argv, cwd=cwd, env=env, stdout=out, stderr=subprocess.STDOUT, preexec_fn=limit_address_space)
        while True:
            pid, status, usage = os.wait4(child.pid, os.WNOHANG)
            if pid:
                child.returncode = os.waitstatus_to_exitcode(status)
                return child.returncode, usage.ru_maxrss, time.time() - start
            if time.time() - start > TIMEOUT_S:
                os.killpg(child.pid, signal.SIGKILL)
                _, _, usage = os.wait4(child.pid, 0)
                return None, usage.ru_maxrss, time.time() - start
            time.sleep(0.05)


def judge(probe: Probe, ws: Path, rc: int | None, rss_kib: int, output: str, report_before: bytes | None) -> tuple[str, str]:
    named = all(n in output for n in probe.needles)
    if rc is None:
        return "hang", f"no exit within {TIMEOUT_S} s"
    if "panicked at" in output or rc == 101:
        return "panic", first_line(output, "panicked")
    if rc < 0 or rc in (134, 137) or "memory allocation of" in output:
        return "abort", f"exit {rc}: " + first_line(output, "memory allocation")
    if probe.check is not None:
        verdict = probe.check(ws, rc, output)
        if verdict is not None:
            return verdict
    if rc == 0:
        if probe.expect == "ok":
            return "ok", ""
        if probe.expect == "warn":
            return ("warned", first_line(output, "WARN")) if named and "WARN" in output else ("accepted", "no warning naming " + ", ".join(probe.needles))
        return "accepted", "exit 0"
    message = error_message(output)
    if rc in (1, 2) and wrote_before_refusing(ws, report_before):
        return "wrote", message
    if probe.memory_bound and rss_kib > MEMORY_LIMIT_KIB:
        return "memory", f"{rss_kib >> 10} MiB before: {message}"
    if probe.expect == "ok":
        return "refused", message
    return ("clear" if named else "vague"), message


def wrote_before_refusing(ws: Path, report_before: bytes | None) -> bool:
    for out in ("new-run", "new-export", "new-animation"):
        if (ws / out).exists():
            return True
    metrics = ws / "run" / "eval" / "metrics.json"
    return report_before is not None and (not metrics.exists() or metrics.read_bytes() != report_before)


def first_line(output: str, marker: str) -> str:
    for line in output.splitlines():
        if marker in line:
            return line.strip()[:300]
    return output.strip().splitlines()[-1][:300] if output.strip() else ""


def error_message(output: str) -> str:
    lines = [l for l in output.splitlines() if l.strip()]
    for i, line in enumerate(lines):
        if line.startswith("Error:") or line.startswith("error:"):
            return " ".join(l.strip() for l in lines[i : i + 4])[:400]
    return lines[-1][:400] if lines else ""


def build_base(bins: Path, base: Path) -> None:
    base.mkdir(parents=True)
    (base / "fast.toml").write_text(FAST_CONFIG)
    steps = [
        [str(bins / "make-dataset"), "--out", "capture", "--views", "4", "--res", "96", "--train-frames", "6", "--test-frames", "3", "--gt-frames", "all"],
        [str(bins / "train"), "--data", "capture", "--out", "run", "--config", "fast.toml"],
        [str(bins / "eval"), "--run", "run", "--no-resolutions"],
        [str(bins / "export"), "--run", "run", "--out", "export"],
    ]
    for argv in steps:
        done = subprocess.run(argv, cwd=base, capture_output=True, text=True)
        if done.returncode != 0:
            sys.exit(f"building the probe base failed at {' '.join(argv)}:\n{done.stdout}\n{done.stderr}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--bin", default="target/release", type=Path, help="folder of the built commands")
    parser.add_argument("--out", default="probe-report", type=Path, help="where probes.md and the logs go")
    parser.add_argument("--only", help="run only the probes whose name contains this")
    args = parser.parse_args()
    bins = args.bin.resolve()
    for command in ("make-dataset", "train", "eval", "export", "animate"):
        if not (bins / command).is_file():
            sys.exit(f"{bins / command}: not built (cargo build --release --workspace)")
    ctx = Context(bins)
    register(ctx)
    probes = [p for p in ctx.probes if not args.only or args.only in p.name]
    args.out.mkdir(parents=True, exist_ok=True)
    logs = args.out / "logs"
    logs.mkdir(exist_ok=True)
    rows = []
    with tempfile.TemporaryDirectory(prefix="vinecs-probes-") as scratch:
        base = Path(scratch) / "base"
        build_base(bins, base)
        for index, probe in enumerate(probes, 1):
            ws = Path(scratch) / f"probe-{index:03}"
            shutil.copytree(base, ws)
            argv = probe.damage(ws)
            metrics = ws / "run" / "eval" / "metrics.json"
            report_before = metrics.read_bytes() if argv and Path(argv[0]).name == "eval" else None
            log = logs / f"{index:03}.log"
            rc, rss, seconds = run_command(argv, ws, log)
            output = log.read_text(errors="replace")
            verdict, detail = judge(probe, ws, rc, rss, output, report_before)
            rows.append((index, probe, verdict, detail, rc, rss, seconds))
            print(f"{index:3} {verdict:9} {probe.name}: {detail[:150]}", flush=True)
            shutil.rmtree(ws, ignore_errors=True)
    write_report(args.out / "probes.md", rows)


def write_report(path: Path, rows) -> None:
    counts: dict[str, int] = {}
    for _, _, verdict, *_ in rows:
        counts[verdict] = counts.get(verdict, 0) + 1
    good = sum(counts.get(v, 0) for v in GOOD)
    lines = [
        "# Bad-input probes",
        "",
        f"{good} of {len(rows)} probes handled well ({', '.join(f'{v} {n}' for v, n in sorted(counts.items()))}).",
        "",
        "| # | class | probe | expects | verdict | exit | peak MiB | s | message |",
        "|---:|---|---|---|---|---:|---:|---:|---|",
    ]
    for index, probe, verdict, detail, rc, rss, seconds in rows:
        detail = detail.replace("|", "\\|")
        lines.append(f"| {index} | {probe.cls} | {probe.name} | {probe.expect} | {verdict} | {rc} | {rss >> 10} | {seconds:.1f} | {detail} |")
    path.write_text("\n".join(lines) + "\n")
    print(f"\n{lines[2]}\nreport: {path}")


if __name__ == "__main__":
    main()
