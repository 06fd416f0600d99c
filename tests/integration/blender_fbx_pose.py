# Poses an FBX in headless Blender the way tests/integration/fbx_e2e_test.cpp poses the same
# rig with its own LBS, and writes Blender's deformed vertices back in the file's frame:
#   blender -b --factory-startup --python blender_fbx_pose.py -- FILE.fbx REST.npy BONE AXIS_X AXIS_Y AXIS_Z DEG OUT.npy
# REST.npy (V, 3) are the vertices in the exporter's frame.  Blender converts axes and units
# on import, so the similarity taking REST to Blender's rest vertices is fitted (Umeyama) and
# used both ways: the rotation (about AXIS through BONE's head, in the exporter's frame) is
# mapped into Blender's world, and the deformed vertices are mapped back.  Prints
# "RESULT {json}" with the fit residual, bone and group counts.
import json
import sys

import numpy as np
import bpy
from mathutils import Matrix

args = sys.argv[sys.argv.index("--") + 1:]
path, rest_path, bone = args[0], args[1], args[2]
axis = np.array([float(a) for a in args[3:6]])
degrees, out_path = float(args[6]), args[7]
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.import_scene.fbx(filepath=path)
meshes = [o for o in bpy.data.objects if o.type == "MESH"]
arm = next(o for o in bpy.data.objects if o.type == "ARMATURE")
body = max(meshes, key=lambda o: len(o.data.vertices))


def world_vertices(ob):
    deps = bpy.context.evaluated_depsgraph_get()
    ev = ob.evaluated_get(deps)
    me = ev.to_mesh()
    co = np.empty(len(me.vertices) * 3)
    me.vertices.foreach_get("co", co)
    ev.to_mesh_clear()
    m = np.array(ob.matrix_world)
    return co.reshape(-1, 3) @ m[:3, :3].T + m[:3, 3]


ours = np.load(rest_path).astype(np.float64)
theirs = world_vertices(body)
assert ours.shape == theirs.shape, (ours.shape, theirs.shape)
# Umeyama: theirs ≈ s · R · ours + t
mo, mt = ours.mean(0), theirs.mean(0)
u, d, vt = np.linalg.svd((theirs - mt).T @ (ours - mo) / len(ours))
sign = np.diag([1, 1, np.sign(np.linalg.det(u @ vt))])
R = u @ sign @ vt
s = np.trace(np.diag(d) @ sign) / ((ours - mo) ** 2).sum(1).mean()
t = mt - s * R @ mo
residual = float(np.abs(s * ours @ R.T + t - theirs).max() / s)

pb = arm.pose.bones[bone]
A = np.array(arm.matrix_world)
head = A[:3, :3] @ np.array(pb.bone.head_local) + A[:3, 3]
a = R @ (axis / np.linalg.norm(axis))
th = np.radians(degrees)
K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
rot = np.eye(3) + np.sin(th) * K + (1 - np.cos(th)) * K @ K
W = np.eye(4)
W[:3, :3] = rot
W[:3, 3] = head - rot @ head
pb.matrix = Matrix((np.linalg.inv(A) @ W @ A @ np.array(pb.matrix)).tolist())
bpy.context.view_layer.update()
posed = (world_vertices(body) - t) @ R / s  # back in the exporter's frame
np.save(out_path, posed.astype(np.float32))
print("RESULT " + json.dumps({"residual": residual, "scale": float(s), "bones": len(arm.data.bones),
                              "groups": len(body.vertex_groups), "vertices": len(body.data.vertices),
                              "armatures": sum(o.type == "ARMATURE" for o in bpy.data.objects)}))
