"""Imports a GLB with Blender's glTF importer and writes what it found as JSON.

usage: blender -b --factory-startup --python scripts/blender_import.py -- FILE.glb OUT.json

Debian's Blender 3.4 importer uses numpy's removed alias `np.bool`; it is restored first.
"""
import json
import sys

import numpy

if not hasattr(numpy, "bool"):
    numpy.bool = bool

import bpy  # noqa: E402

glb, out = sys.argv[sys.argv.index("--") + 1 :][:2]
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.import_scene.gltf(filepath=glb)
armatures = [o for o in bpy.data.objects if o.type == "ARMATURE"]
meshes = [o for o in bpy.data.objects if o.type == "MESH"]
keys = [m.data.shape_keys.key_blocks.keys() for m in meshes if m.data.shape_keys]
actions = [{"name": a.name, "frame_range": list(a.frame_range)} for a in bpy.data.actions]
result = {
    "armatures": len(armatures),
    "bones": sum(len(a.data.bones) for a in armatures),
    "meshes": len(meshes),
    "vertices": sum(len(m.data.vertices) for m in meshes),
    "shape_keys": keys[0] if keys else [],
    "actions": actions,
    "fps": bpy.context.scene.render.fps,
}
with open(out, "w") as f:
    json.dump(result, f, indent=1)
print(json.dumps(result))
