#!/usr/bin/env python3
"""Feeds bad inputs to every command (`make-dataset`, `perturb`, `import-dynacap`, `train`,
`reconstruct`, `eval`, `pose`, `export`, `animate`) and sorts what each command did.

    python3 scripts/probe_bad_input.py [--bin target/release] [--out probe-report] [--only NAME] [--quick]

The whole set takes ten minutes or so; run it after touching a reader, a command's checks or
the order in which a command validates and writes. `--quick` runs one probe or two per class
and command, as the test command (scripts/test.sh) does.

Every probe copies a small generated capture (4 views, 96 px, 9 frames) together with a run
trained on it and its export, damages one thing, runs one command under `timeout` and a 12 GiB
address-space limit, and gets one verdict:

- `clear`: refused, exit code 1 or 2, and the output names what the probe expects (the file,
  the field or the flag); for probes that expect a warning, refusing this way is fine too;
- `warned` / `ok`: ran to the end and printed the expected warning / was expected to run;
- `vague`: refused without naming the expected file or field;
- `refused`: refused an input it should have taken;
- `accepted`: exit 0 where the input must be refused, or no warning where one is expected;
- `panic`, `abort` (killed by a signal, an allocation failure), `hang` (ran past the limit);
- `wrote`: refused, but only after it had written into its output folder (a retry is refused
  and `--resume` fails), or left a staging folder behind, or rewrote the report it refused to
  replace;
- `memory`: peak resident memory over 1 GiB on an input that must be refused cheaply.

GOOD is clear, warned and ok; WEAK is vague and refused; everything else is BAD. The script
exits with an error when any probe is not GOOD, so that a message that stops naming its file
fails the test command too. The report (`probes.md`, a table and the
counts) goes to --out. Only the standard library is used, so any Python 3.9+ runs it; the
commands come from --bin (build them with `cargo build --release --workspace` first).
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
# Refused, but without naming what was wrong (or refused where it should have run).
WEAK = ("vague", "refused")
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
    cwd: str | None = None  # the folder of the workspace the command runs in


@dataclass
class Context:
    bins: Path
    base: Path | None = None
    probes: list[Probe] = field(default_factory=list)
    quick_names: set[str] = field(default_factory=set)  # the subset `--quick` runs (CI)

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

    register_other_commands(ctx, add)


def register_other_commands(ctx: "Context", add) -> None:
    """Every command besides train and eval, and what they share with them: out-of-range
    numbers that would give NaN, requests sized by a flag, strict option files, graphs that
    are not what character.json says, outputs checked before any work and written whole,
    damaged files and byte-order marks. Classes 33.1 to 33.7 follow the bad-input issue."""
    bins = ctx.bins
    quick = ctx.quick_names

    def cmd(name: str, *args: str) -> list[str]:
        return [str(bins / name), *args]

    def probe(name, cls, expect, needles, damage, check=None, is_quick=False):
        add(name, cls, expect, needles, damage, check)
        if is_quick:
            quick.add(name)

    def refuse(name, cls, needles, argv: list[str], is_quick=False, before: Callable[[Path], None] | None = None):
        def damage(ws: Path) -> list[str]:
            if before is not None:
                before(ws)
            return argv

        probe(name, cls, "error", needles, damage, None, is_quick)

    def accept(name, cls, argv: list[str], before: Callable[[Path], None] | None = None, produced: str | None = None):
        def damage(ws: Path) -> list[str]:
            if before is not None:
                before(ws)
            return argv

        def check(ws: Path, rc: int, output: str):
            if rc == 0 and produced is not None and not (ws / produced).exists():
                return "accepted", f"exit 0 but {produced} was not written"
            return None

        probe(name, cls, "ok", [], damage, check)

    j = len(json.loads((ctx.base / "capture" / "skeleton.json").read_text())["joints"]) if ctx.base else 19

    def motion_with(rotation=None, root=None, joint=1) -> bytes:
        rotations = [[0.0, 0.0, 0.0] for _ in range(j)]
        if rotation is not None:
            rotations[joint] = rotation
        frame = {"frame": 3, "root_translation": root or [0.0, 0.0, 0.0], "rotations": rotations}
        return json.dumps({"frames": [frame]}).encode()

    def write(rel: str, content: bytes):
        def change(ws: Path) -> None:
            path = ws / rel
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_bytes(content)

        return change

    def edit(rel: str, change: Callable[[dict], None]):
        return lambda ws: edit_json(ws / rel, change)

    # --- make-dataset ---------------------------------------------------------------------------
    make = lambda *a: cmd("make-dataset", "--out", "new-capture", *a)  # noqa: E731
    for flag, value, is_quick in [
        ("--res", "100000", True), ("--res", "0", False), ("--res", "8", False),
        ("--views", "100000000", True), ("--views", "0", False),
        ("--train-frames", "1000000000", True), ("--train-frames", "0", False), ("--test-frames", "100000000", False),
        ("--fps", "nan", False), ("--fps", "0", False), ("--fps", "1e30", False), ("--clip", "99", False),
    ]:
        refuse(f"make-dataset {flag} {value}", "33.2", [flag if flag != "--clip" else "clip"], make(flag, value), is_quick)
    refuse("make-dataset --character missing", "33.6", ["missing.gltf"], make("--character", "missing.gltf"))
    refuse("make-dataset --character garbage", "33.6", ["garbage.gltf"], make("--character", "garbage.gltf"), before=write("garbage.gltf", b"{nope"))
    refuse("make-dataset --motion bogus", "33.3", ["--motion"], make("--motion", "bogus"))
    refuse("make-dataset --out a file", "33.5", ["not a folder"], cmd("make-dataset", "--out", "fast.toml"), True)
    refuse("make-dataset --out a capture", "33.5", ["not empty"], cmd("make-dataset", "--out", "capture"))
    refuse("make-dataset --out under a missing folder", "33.5", ["parent folder"], cmd("make-dataset", "--out", "no/such/capture"))

    def refused_then_retried(ws: Path) -> list[str]:
        subprocess.run(make("--res", "100000"), cwd=ws, capture_output=True)
        return make("--views", "2", "--res", "32", "--train-frames", "2", "--test-frames", "1")

    def retried(ws: Path, rc: int, output: str):
        return None if rc != 0 or (ws / "new-capture" / "subject.json").exists() else ("accepted", "no capture written")

    probe("make-dataset retried after a refusal", "33.5", "ok", [], refused_then_retried, retried, True)

    # --- perturb --------------------------------------------------------------------------------
    perturb = lambda *a: cmd("perturb", "--data", "capture", "--out", "new-perturbed", *a)  # noqa: E731
    for flag, value in [("--pose-noise", "-1"), ("--pose-noise", "nan"), ("--pose-noise", "1e9"), ("--root-noise", "1e9"), ("--mask-noise", "1e9"), ("--pose-noise-frames", "-1"), ("--pose-noise-frames", "nan")]:
        refuse(f"perturb {flag} {value}", "33.2", [flag], perturb(f"{flag}={value}"))
    refuse("perturb --data missing", "33.5", ["no-such"], cmd("perturb", "--data", "no-such", "--out", "new-perturbed"))
    refuse("perturb --out a capture", "33.5", ["not empty"], cmd("perturb", "--data", "capture", "--out", "run"))
    refuse("perturb a capture with a damaged motion", "33.5", ["motion.json"], perturb("--pose-noise", "1"), before=write("capture/motion.json", b"{"))
    refuse("perturb --mask-noise of a keyed capture", "33.3", ["mask-noise"], perturb("--mask-noise", "1"), before=lambda ws: shutil.rmtree(ws / "capture" / "masks"))
    accept("perturb --test-poses", "33.5", perturb("--pose-noise", "1", "--test-poses"), produced="new-perturbed/motion.json")
    accept("perturb --pose-noise-frames", "33.5", perturb("--pose-noise", "1", "--pose-noise-frames", "10"), produced="new-perturbed/motion.json")

    # --- import-dynacap -------------------------------------------------------------------------
    dynacap = lambda *a: cmd("import-dynacap", "--out", "new-capture", *a)  # noqa: E731
    refuse("import-dynacap --resize 100000", "33.2", ["--resize"], dynacap("--root", "capture", "--resize", "100000"), True)
    refuse("import-dynacap --resize 0", "33.2", ["--resize"], dynacap("--root", "capture", "--resize", "0"))
    refuse("import-dynacap --step 0", "33.3", ["--step"], dynacap("--root", "capture", "--step", "0"))
    refuse("import-dynacap --fps nan", "33.3", ["--fps"], dynacap("--root", "capture", "--fps", "nan"))
    refuse("import-dynacap --root missing", "33.5", ["no-such"], dynacap("--root", "no-such"))
    refuse("import-dynacap --root no DynaCap folder", "33.5", ["calibration"], dynacap("--root", "capture"))
    refuse("import-dynacap --out a capture", "33.5", ["not empty"], cmd("import-dynacap", "--root", "capture", "--out", "capture"))

    # --- reconstruct ----------------------------------------------------------------------------
    def reconstruct(*a: str, out: str = "new-reconstruction") -> list[str]:
        return cmd("reconstruct", "--data", "capture", "--out", out, "--resolution", "16", "--iterations", "2", *a)

    def options_file(change: Callable[[dict], None]):
        def before(ws: Path) -> None:
            defaults = json.loads((ctx.base / "reconstruction-options.json").read_text())
            change(defaults)
            (ws / "options.json").write_text(json.dumps(defaults))

        return before

    option_probes = [
        ("unknown key", lambda o: o["refine"].__setitem__("rays_per_iteraton", 10), ["rays_per_iteraton"]),
        ("rays_per_iteration 0", lambda o: o["refine"].__setitem__("rays_per_iteration", 0), ["rays_per_iteration"]),
        ("rebuild_every 0", lambda o: o["refine"].__setitem__("rebuild_every", 0), ["rebuild_every"]),
        ("sdf_step -1e30", lambda o: o["refine"].__setitem__("sdf_step", -1e30), ["sdf_step"]),
        ("samples_per_ray 10^9", lambda o: o["refine"].__setitem__("samples_per_ray", 10**9), ["samples_per_ray"]),
        ("band 0", lambda o: o["refine"].__setitem__("band", 0.0), ["band"]),
        ("eikonal weight NaN", lambda o: o["refine"].__setitem__("eikonal_weight", "nan"), ["eikonal_weight"]),
        ("top-level unknown key", lambda o: o.__setitem__("resolutoin", 64), ["resolutoin"]),
    ]
    for label, change, needles in option_probes:
        refuse(f"reconstruct --options {label}", "33.3", needles, reconstruct("--options", "options.json"), label == "unknown key", before=options_file(change))
    refuse("reconstruct --options garbage", "33.3", ["options.json"], reconstruct("--options", "options.json"), before=write("options.json", b"[1,"))
    refuse("reconstruct --hull-tolerance 100", "33.3", ["--hull-tolerance"], reconstruct("--hull-tolerance", "100"), True)
    refuse("reconstruct --resolution 100000", "33.2", ["--resolution"], cmd("reconstruct", "--data", "capture", "--out", "new-reconstruction", "--resolution", "100000"))
    refuse("reconstruct --iterations 10^7", "33.3", ["--iterations"], cmd("reconstruct", "--data", "capture", "--out", "new-reconstruction", "--iterations", "10000000"))
    refuse("reconstruct --key-tolerance 1000", "33.3", ["--key-tolerance"], reconstruct("--key-tolerance", "1000"))
    refuse("reconstruct --out a file", "33.5", ["not a folder"], reconstruct(out="fast.toml"), True)
    refuse("reconstruct --out a capture", "33.5", ["not empty"], reconstruct(out="capture"))
    accept("reconstruct --options with a byte-order mark", "33.7", reconstruct("--options", "options.json"), before=lambda ws: (ws / "options.json").write_bytes(b"\xef\xbb\xbf" + (ctx.base / "reconstruction-options.json").read_bytes()), produced="new-reconstruction/mesh.obj")

    # --- pose -------------------------------------------------------------------------------------
    pose = lambda motion="motion.json", out="new-poses", run="run": cmd("pose", "--run", run, "--motion", motion, "--out", out)  # noqa: E731
    refuse("pose a rotation of 1e30 rad", "33.1", ["motion.json", "rotations[1]"], pose(), True, before=write("motion.json", motion_with([1e30, 0, 0])))
    refuse("pose a rotation of 1e5 rad", "33.1", ["motion.json", "rotations[1]"], pose(), before=write("motion.json", motion_with([1e5, 0, 0])))
    refuse("pose a root at 1e30 m", "33.1", ["motion.json", "root_translation"], pose(), before=write("motion.json", motion_with(root=[1e30, 0, 0])))
    accept("pose a motion with a byte-order mark", "33.7", pose(), before=write("motion.json", b"\xef\xbb\xbf" + motion_with()), produced="new-poses/000003.ply")
    refuse("pose a run of huge parameters", "33.1", ["skinning.bpk"], pose(), True, before=lambda ws: (write("motion.json", motion_with())(ws), fill_middle(ws / "run" / "skinning.bpk", 0x7F)))
    refuse("pose --out a file", "33.5", ["not a folder"], pose(out="fast.toml"), before=write("motion.json", motion_with()))
    refuse("pose --out a capture", "33.5", ["not empty"], pose(out="capture"), before=write("motion.json", motion_with()))
    refuse("pose --run missing", "33.5", ["no-such-run"], pose(run="no-such-run"), before=write("motion.json", motion_with()))

    # --- export -----------------------------------------------------------------------------------
    gltf = lambda *a, out="new.glb": cmd("export", "--run", "run", "--format", "gltf", "--out", out, *a)  # noqa: E731
    refuse("export gltf a motion of 1e30 rad", "33.1", ["motion.json", "rotations[1]"], gltf("--motion", "motion.json"), True, before=write("motion.json", motion_with([1e30, 0, 0])))
    refuse("export gltf --out a folder", "33.5", ["--out", "folder"], gltf(out="capture"))
    refuse("export gltf --targets 100000", "33.2", ["--targets"], gltf("--targets", "100000"))
    refuse("export onnx --out a capture", "33.5", ["not empty"], cmd("export", "--run", "run", "--out", "capture"), True)
    refuse("export a run of huge parameters", "33.1", ["skinning.bpk"], cmd("export", "--run", "run", "--out", "new-export"), before=lambda ws: fill_middle(ws / "run" / "skinning.bpk", 0x7F))
    accept("export onnx over an earlier export", "33.5", cmd("export", "--run", "run", "--out", "export"), produced="export/character.json")

    # --- animate ----------------------------------------------------------------------------------
    animate = lambda motion="motion.json", out="new-animation": cmd("animate", "--export", "export", "--motion", motion, "--out", out)  # noqa: E731
    refuse("animate a rotation of 1e30 rad", "33.1", ["motion.json", "rotations[1]"], animate(), True, before=write("motion.json", motion_with([1e30, 0, 0])))
    refuse("animate a rotation of 1e5 rad", "33.1", ["motion.json", "rotations[1]"], animate(), before=write("motion.json", motion_with([1e5, 0, 0])))
    refuse("animate a root at 1e30 m", "33.1", ["root_translation"], animate(), before=write("motion.json", motion_with(root=[1e30, 0, 0])))
    accept("animate a rotation of 999 rad", "33.1", animate(), before=write("motion.json", motion_with([999.0, 0, 0])), produced="new-animation/000003.ply")
    accept("animate a motion with a byte-order mark", "33.7", animate(), before=write("motion.json", b"\xef\xbb\xbf" + motion_with()), produced="new-animation/000003.ply")
    manifest_probes = [
        ("half_extent 0", lambda v: v["skinning"]["point_graph"]["encoding"].__setitem__("half_extent", 0.0), ["half_extent"], True),
        ("prior_epsilon -1", lambda v: v["skinning"].__setitem__("prior_epsilon", -1.0), ["prior_epsilon"], True),
        ("frequencies 1000", lambda v: v["skinning"]["graph"]["encoding"].__setitem__("frequencies", 1000), ["frequencies"], False),
        ("centre 1e30", lambda v: v["albedo_net"]["encoding"].__setitem__("centre", [1e30, 0, 0]), ["centre"], False),
        ("a graph file outside the folder", lambda v: v["albedo_net"].__setitem__("file", "../albedo_net.onnx"), ["albedo_net.file"], False),
        ("10^12 template vertices", lambda v: v["template"].__setitem__("vertices", 10**12), ["template.vertices"], False),
        ("a joint offset of 1e30", lambda v: v["skeleton"][1].__setitem__("offset", [1e30, 0, 0]), ["skeleton[1]"], False),
        ("canonical rotation of 1e30", lambda v: v["canonical_pose"]["rotations"].__setitem__(1, [1e30, 0, 0]), ["canonical_pose"], False),
    ]
    for label, change, needles, is_quick in manifest_probes:
        refuse(f"animate character.json {label}", "33.1", ["character.json", *needles] if "canonical" not in label else needles, animate(), is_quick, before=lambda ws, change=change: (write("motion.json", motion_with())(ws), edit_json(ws / "export" / "character.json", change)))
    swap = lambda ws: (write("motion.json", motion_with())(ws), shutil.copy(ws / "export" / "albedo_net.onnx", ws / "export" / "skin_net.onnx"))  # noqa: E731
    refuse("animate another graph as skin_net.onnx", "33.4", ["skin_net.onnx"], animate(), True, before=swap)
    swap_points = lambda ws: (write("motion.json", motion_with())(ws), shutil.copy(ws / "export" / "albedo_net.onnx", ws / "export" / "skin_net_points.onnx"))  # noqa: E731
    refuse("animate another graph as skin_net_points.onnx", "33.4", ["skin_net_points.onnx"], animate(), before=swap_points)

    def far_template(ws: Path) -> None:
        write("motion.json", motion_with())(ws)
        path = ws / "export" / "template.ply"
        data = bytearray(path.read_bytes())
        start = data.index(b"end_header\n") + len(b"end_header\n")
        data[start : start + 4] = struct.pack("<f", 1e30)
        path.write_bytes(bytes(data))

    refuse("animate a template vertex at 1e30", "33.1", ["template.ply", "vertex 0"], animate(), before=far_template)
    refuse("animate --out a file", "33.5", ["not a folder"], animate(out="fast.toml"), before=write("motion.json", motion_with()))
    refuse("animate --out a capture", "33.5", ["not empty"], animate(out="capture"), True, before=write("motion.json", motion_with()))
    refuse("animate --out under a missing folder", "33.5", ["parent folder"], animate(out="no/such/out"), before=write("motion.json", motion_with()))

    def animated_twice(ws: Path) -> list[str]:
        write("motion.json", motion_with())(ws)
        subprocess.run(animate(), cwd=ws, capture_output=True)
        return animate()

    probe("animate over an earlier animation", "33.5", "ok", [], animated_twice, None)

    # --- train and eval: what the same classes reach there ----------------------------------------
    def config(text: str):
        return lambda ws: (ws / "probe.toml").write_text(FAST_CONFIG + "\n" + text)

    train = ctx.train(config="probe.toml")
    refuse("train learning_rate 1e30", "33.3", ["skinning.learning_rate"], train, True, before=lambda ws: (ws / "probe.toml").write_text(FAST_CONFIG.replace("[skinning]\n", "[skinning]\nlearning_rate = 1e30\n")))
    refuse("train pose refinement learning_rate 10", "33.3", ["pose_refinement.learning_rate"], train, before=config("[pose_refinement]\nlearning_rate = 10.0"))
    refuse("train silhouette_data_to_model -1", "33.3", ["silhouette_data_to_model"], train, before=lambda ws: (ws / "probe.toml").write_text("silhouette_data_to_model = -1.0\n" + FAST_CONFIG))
    refuse("train a loss weight of 1e30", "33.3", ["losses.laplacian"], train, before=config("[losses]\nlaplacian = 1e30"))
    refuse("train displacement_scale 0", "33.3", ["displacement_scale"], train, before=lambda ws: (ws / "probe.toml").write_text("displacement_scale = 0.0\n" + FAST_CONFIG))
    accept("train a config with a byte-order mark", "33.7", ctx.train(config="probe.toml"), before=lambda ws: (ws / "probe.toml").write_bytes(b"\xef\xbb\xbf" + FAST_CONFIG.encode()), produced="new-run/train_summary.json")

    def capture_json(rel: str, change: Callable[[dict], None]):
        return lambda ws: edit_json(ws / "capture" / rel, change)

    refuse("train a motion rotation of 1e30 rad", "33.1", ["motion.json", "rotations[2]"], ctx.train(), True, before=capture_json("motion.json", lambda v: v["frames"][1]["rotations"].__setitem__(2, [1e30, 0, 0])))
    refuse("train a motion rotation of 1e5 rad", "33.1", ["motion.json", "rotations[2]"], ctx.train(), before=capture_json("motion.json", lambda v: v["frames"][1]["rotations"].__setitem__(2, [1e5, 0, 0])))
    refuse("train a root translation of 1e30 m", "33.1", ["motion.json", "root_translation"], ctx.train(), before=capture_json("motion.json", lambda v: v["frames"][1].__setitem__("root_translation", [1e30, 0, 0])))
    refuse("train a joint offset of 1e30 m", "33.1", ["skeleton.json", "offset"], ctx.train(), before=capture_json("skeleton.json", lambda v: v["joints"][1].__setitem__("offset", [1e30, 0, 0])))
    refuse("train a camera 1e30 m away", "33.1", ["cameras.json", "t"], ctx.train(), before=capture_json("cameras.json", lambda v: v["cameras"][0].__setitem__("t", [1e30, 0, 0])))

    def far_vertex(ws: Path) -> None:
        path = ws / "capture" / "template" / "mesh.obj"
        lines = path.read_text().splitlines()
        first = next(i for i, l in enumerate(lines) if l.startswith("v "))
        lines[first] = "v 1e30 0 0" + "".join(" " + x for x in lines[first].split()[4:])
        path.write_text("\n".join(lines) + "\n")

    refuse("train a template vertex at 1e30 m", "33.1", ["mesh.obj", "vertex 0"], ctx.train(), before=far_vertex)
    accept("train a subject.json with a byte-order mark", "33.7", ctx.train(), before=lambda ws: (ws / "capture" / "subject.json").write_bytes(b"\xef\xbb\xbf" + (ws / "capture" / "subject.json").read_bytes()), produced="new-run/train_summary.json")

    refuse("eval a run of huge parameters", "33.1", ["skinning.bpk"], ctx.eval(), True, before=lambda ws: fill_middle(ws / "run" / "skinning.bpk", 0x7F))
    refuse("eval model.json with half_extent 0", "33.1", ["model.json", "half_extent"], ctx.eval(), before=edit("run/model.json", lambda v: v["skin_net"]["encoding"].__setitem__("half_extent", 0.0)))
    refuse("eval model.json with hidden 10^9", "33.2", ["model.json", "hidden"], ctx.eval(), before=edit("run/model.json", lambda v: v["albedo_net"].__setitem__("hidden", 10**9)))

    def trailing_gt(ws: Path) -> None:
        path = ws / "capture" / "gt" / "000006.ply"
        path.write_bytes(path.read_bytes() + bytes(4096))

    refuse("eval a gt PLY with trailing bytes", "33.6", ["000006.ply", "after the last element"], ctx.eval(), True, before=trailing_gt)
    accept("eval from another folder", "33.7", [str(bins / "eval"), "--run", "../run", "--no-resolutions"], before=lambda ws: (ws / "elsewhere").mkdir())
    ctx.probes[-1].cwd = "elsewhere"

    def resume(change: Callable[[Path], None]):
        def damage(ws: Path) -> list[str]:
            (ws / "run" / "train_summary.json").unlink()
            change(ws)
            return [str(bins / "train"), "--out", "run", "--resume"]

        return damage

    def cut_losses(ws: Path) -> None:
        path = ws / "run" / "checkpoint" / "losses.csv"
        path.write_text("".join(l + "\n" for l in path.read_text().splitlines()[:2]))

    probe("--resume with losses.csv cut short", "33.6", "error", ["losses.csv"], resume(cut_losses), None, True)
    probe("--resume with a damaged optimiser state", "33.6", "error", ["optimizer.bpk", "damaged"], resume(lambda ws: fill_middle(ws / "run" / "checkpoint" / "optimizer.bpk", 0xFF, 16)), None, True)
    probe("--resume with huge network parameters", "33.6", "error", ["skinning.bpk"], resume(lambda ws: fill_middle(ws / "run" / "checkpoint" / "skinning.bpk", 0x7F)))


def fill_middle(path: Path, value: int, length: int = 512) -> None:
    """Sets `length` bytes in the middle of `path` to `value` (0x7F: floats of 3.4e38)."""
    data = bytearray(path.read_bytes())
    middle = len(data) // 2
    data[middle - length // 2 : middle + length // 2] = bytes([value]) * length
    path.write_bytes(bytes(data))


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


OUTPUTS = ("new-run", "new-export", "new-animation", "new-capture", "new-perturbed", "new-reconstruction", "new-poses", "new.glb")


def wrote_before_refusing(ws: Path, report_before: bytes | None) -> bool:
    for out in OUTPUTS:
        if (ws / out).exists():
            return True
    # A staging folder or file left beside an output (`.NAME.partial-...`).
    if any(p.name.startswith(".") and ".partial-" in p.name for p in ws.iterdir()):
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
        # A small reconstruction: its options.json is what the reconstruct probes damage.
        [str(bins / "reconstruct"), "--data", "capture", "--out", "reconstruction", "--resolution", "16", "--iterations", "2"],
    ]
    for argv in steps:
        done = subprocess.run(argv, cwd=base, capture_output=True, text=True)
        if done.returncode != 0:
            sys.exit(f"building the probe base failed at {' '.join(argv)}:\n{done.stdout}\n{done.stderr}")
    shutil.move(base / "reconstruction" / "options.json", base / "reconstruction-options.json")
    shutil.rmtree(base / "reconstruction")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--bin", default="target/release", type=Path, help="folder of the built commands")
    parser.add_argument("--out", default="probe-report", type=Path, help="where probes.md and the logs go")
    parser.add_argument("--only", help="run only the probes whose name contains this")
    parser.add_argument("--quick", action="store_true", help="run only the quick subset (one probe per class and command; CI)")
    args = parser.parse_args()
    bins = args.bin.resolve()
    for command in ("make-dataset", "perturb", "import-dynacap", "train", "reconstruct", "eval", "pose", "export", "animate"):
        if not (bins / command).is_file():
            sys.exit(f"{bins / command}: not built (cargo build --release --workspace)")
    args.out.mkdir(parents=True, exist_ok=True)
    logs = args.out / "logs"
    logs.mkdir(exist_ok=True)
    rows = []
    with tempfile.TemporaryDirectory(prefix="vinecs-probes-") as scratch:
        base = Path(scratch) / "base"
        build_base(bins, base)
        ctx = Context(bins, base)
        register(ctx)
        probes = [p for p in ctx.probes if (not args.only or args.only in p.name) and (not args.quick or p.name in ctx.quick_names)]
        for index, probe in enumerate(probes, 1):
            ws = Path(scratch) / f"probe-{index:03}"
            shutil.copytree(base, ws)
            argv = probe.damage(ws)
            metrics = ws / "run" / "eval" / "metrics.json"
            report_before = metrics.read_bytes() if argv and Path(argv[0]).name == "eval" else None
            log = logs / f"{index:03}.log"
            rc, rss, seconds = run_command(argv, ws / probe.cwd if probe.cwd else ws, log)
            output = log.read_text(errors="replace")
            verdict, detail = judge(probe, ws, rc, rss, output, report_before)
            rows.append((index, probe, verdict, detail, rc, rss, seconds))
            print(f"{index:3} {verdict:9} {probe.name}: {detail[:150]}", flush=True)
            shutil.rmtree(ws, ignore_errors=True)
    not_good = write_report(args.out / "probes.md", rows)
    if not_good:
        sys.exit(f"{not_good} probes not GOOD (see {args.out / 'probes.md'})")


def write_report(path: Path, rows) -> int:
    """Writes the table; returns how many probes are WEAK or BAD."""
    counts: dict[str, int] = {}
    for _, _, verdict, *_ in rows:
        counts[verdict] = counts.get(verdict, 0) + 1
    good = sum(counts.get(v, 0) for v in GOOD)
    weak = sum(counts.get(v, 0) for v in WEAK)
    bad = len(rows) - good - weak
    lines = [
        "# Bad-input probes",
        "",
        f"GOOD {good} / WEAK {weak} / BAD {bad} of {len(rows)} probes ({', '.join(f'{v} {n}' for v, n in sorted(counts.items()))}).",
        "",
        "| # | class | probe | expects | verdict | exit | peak MiB | s | message |",
        "|---:|---|---|---|---|---:|---:|---:|---|",
    ]
    for index, probe, verdict, detail, rc, rss, seconds in rows:
        detail = detail.replace("|", "\\|")
        lines.append(f"| {index} | {probe.cls} | {probe.name} | {probe.expect} | {verdict} | {rc} | {rss >> 10} | {seconds:.1f} | {detail} |")
    path.write_text("\n".join(lines) + "\n")
    print(f"\n{lines[2]}\nreport: {path}")
    return weak + bad


if __name__ == "__main__":
    main()
