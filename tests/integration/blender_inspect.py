# Headless Blender check of a rigged GLB, FBX or VRM (tests/integration/blender_test.cpp):
#   blender -b --factory-startup --python blender_inspect.py -- FILE [BONE DEGREES]
# Imports FILE and prints one line "RESULT {json}": per mesh object its vertex count, vertex
# groups, shape keys, UV layers, materials, parent and modifiers; the armatures' bone names;
# the images (size, packed).  With BONE and DEGREES it also rotates that pose bone about its
# local X axis and reports, per mesh, how far the evaluated vertices moved (max, in metres).
import json
import sys

import numpy as np

if "bool" not in vars(np):  # Blender 3.4's glTF importer still says np.bool (gone in numpy 1.24)
    np.bool = bool

import bpy
from mathutils import Euler

args = sys.argv[sys.argv.index("--") + 1:]
path = args[0]
bpy.ops.wm.read_factory_settings(use_empty=True)
lower = path.lower()
if lower.endswith((".glb", ".gltf", ".vrm")):
    bpy.ops.import_scene.gltf(filepath=path)
elif lower.endswith(".fbx"):
    bpy.ops.import_scene.fbx(filepath=path)
else:
    raise SystemExit("unknown file type: " + path)


def evaluated_positions(ob):
    deps = bpy.context.evaluated_depsgraph_get()
    me = ob.evaluated_get(deps).to_mesh()
    co = np.empty(len(me.vertices) * 3)
    me.vertices.foreach_get("co", co)
    ob.evaluated_get(deps).to_mesh_clear()
    return co.reshape(-1, 3) @ np.array(ob.matrix_world)[:3, :3].T + np.array(ob.matrix_world)[:3, 3]


meshes = [ob for ob in bpy.data.objects if ob.type == "MESH"]
out = {"meshes": [], "armatures": [], "images": []}
for ob in meshes:
    me = ob.data
    out["meshes"].append({
        "name": ob.name, "vertices": len(me.vertices), "groups": sorted(g.name for g in ob.vertex_groups),
        "shape_keys": len(me.shape_keys.key_blocks) if me.shape_keys else 0, "uv_layers": len(me.uv_layers),
        "materials": [m.name for m in me.materials if m], "parent": ob.parent.name if ob.parent else None,
        "modifiers": [m.type for m in ob.modifiers]})
for ob in bpy.data.objects:
    if ob.type == "ARMATURE":
        out["armatures"].append({"name": ob.name, "bones": sorted(b.name for b in ob.data.bones)})
for im in bpy.data.images:
    out["images"].append({"name": im.name, "size": list(im.size), "packed": im.packed_file is not None})

if len(args) >= 3:
    bone, degrees = args[1], float(args[2])
    arm = next(ob for ob in bpy.data.objects if ob.type == "ARMATURE")
    before = {ob.name: evaluated_positions(ob) for ob in meshes}
    pb = arm.pose.bones[bone]
    pb.rotation_mode = "XYZ"
    pb.rotation_euler = Euler((np.radians(degrees), 0, 0), "XYZ")
    bpy.context.view_layer.update()
    out["moved"] = {ob.name: float(np.abs(evaluated_positions(ob) - before[ob.name]).max()) for ob in meshes}
print("RESULT " + json.dumps(out))
