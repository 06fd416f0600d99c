# The Blender add-on (client/blender) in headless Blender against a live rig-server:
#   blender -b --factory-startup --python blender_addon_check.py -- ADDON_ZIP ADDRESS MESH (.glb/.gltf)
# Installs and enables the add-on, makes a user's object (the meshes of MESH joined, their
# old rig stripped, a modifier of its own added), runs the operator, and prints
# "RESULT {json}": the armature (parent, bones), the object's vertex groups, modifiers,
# materials, UV layers and shape keys before and after, and how far the mesh moves when
# leftUpperArm turns 45°.
import json
import sys

import numpy as np

if "bool" not in vars(np):  # Blender 3.4's glTF importer still says np.bool (gone in numpy 1.24)
    np.bool = bool

import bpy
from mathutils import Euler

zip_path, address, mesh_path = sys.argv[sys.argv.index("--") + 1:][:3]
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.preferences.addon_install(filepath=zip_path, overwrite=True)
bpy.ops.preferences.addon_enable(module="autorig_blender")
bpy.context.preferences.addons["autorig_blender"].preferences.address = address

bpy.ops.import_scene.gltf(filepath=mesh_path)
meshes = [o for o in bpy.data.objects if o.type == "MESH"]
for o in meshes:  # free of the old rig, where the importer placed them
    world = o.matrix_world.copy()
    o.parent = None
    o.matrix_world = world
    for m in list(o.modifiers):
        o.modifiers.remove(m)
    o.vertex_groups.clear()
for o in list(bpy.data.objects):
    if o.type != "MESH":
        bpy.data.objects.remove(o, do_unlink=True)
body = max(meshes, key=lambda o: len(o.data.vertices))
for o in meshes:  # one object, as a user would model it
    o.select_set(True)
bpy.context.view_layer.objects.active = body
bpy.ops.object.join()
body.modifiers.new(name="users_own", type="WEIGHTED_NORMAL")


def state(ob):
    me = ob.data
    return {"materials": [m.name for m in me.materials if m], "uv_layers": [u.name for u in me.uv_layers],
            "shape_keys": len(me.shape_keys.key_blocks) if me.shape_keys else 0,
            "location": list(ob.location), "vertices": len(me.vertices)}


def evaluated(ob):
    deps = bpy.context.evaluated_depsgraph_get()
    me = ob.evaluated_get(deps).to_mesh()
    co = np.empty(len(me.vertices) * 3)
    me.vertices.foreach_get("co", co)
    ob.evaluated_get(deps).to_mesh_clear()
    return co.reshape(-1, 3)


before = state(body)
bpy.context.view_layer.objects.active = body
body.select_set(True)
result = bpy.ops.autorig.rig_selected()
out = {"operator": sorted(result), "before": before, "after": state(body),
       "groups": sorted(g.name for g in body.vertex_groups), "modifiers": [m.type for m in body.modifiers]}
arms = [o for o in bpy.data.objects if o.type == "ARMATURE"]
if arms:
    arm = arms[0]
    out["armature"] = {"parent": arm.parent.name if arm.parent else None, "bones": sorted(b.name for b in arm.data.bones)}
    rest = evaluated(body)
    pb = arm.pose.bones["leftUpperArm"]
    pb.rotation_mode = "XYZ"
    pb.rotation_euler = Euler((np.radians(45), 0, 0), "XYZ")
    bpy.context.view_layer.update()
    out["moved"] = float(np.abs(evaluated(body) - rest).max())
    out["extent"] = float(np.abs(rest.max(axis=0) - rest.min(axis=0)).max())
out["body"] = body.name
print("RESULT " + json.dumps(out))
