"""autorig for Blender: rig the selected mesh object with rig-server.

View3D › Sidebar › autorig › "Rig selected mesh": the object's own mesh (its vertices in
object space, triangulated faces) goes to rig-server; the 22-joint skeleton comes back as an
armature parented to *your* object (identity transform beneath it, so it follows the
object), with one vertex group per joint and an Armature modifier added last.  Materials,
UVs, shape keys and the other modifiers are not touched.  The server address and token
are in the add-on's preferences.

Works with Blender 3.4 (Debian) and 4.x: it uses neither the glTF importer (Blender 3.4's
breaks on numpy ≥ 1.24) nor any bpy API 4.x removed.  It talks gRPC through the autorig
Python client bundled beside this file (client/python) and needs `grpcio` and `protobuf`
in Blender's Python: Debian's Blender uses the system Python (apt install python3-grpcio);
an official Blender build needs `<blender>/python/bin/python3 -m pip install grpcio protobuf`.
"""

bl_info = {
    "name": "autorig",
    "author": "autorig",
    "version": (1, 0, 0),
    "blender": (3, 4, 0),
    "location": "View3D > Sidebar > autorig",
    "description": "Rig the selected mesh with rig-server: 22-bone armature, vertex groups, Armature modifier",
    "category": "Rigging",
}

import os
import sys

import bpy

_HERE = os.path.dirname(os.path.abspath(__file__))


def _client_module():
    """The bundled autorig client (this folder holds the `autorig` package)."""
    if _HERE not in sys.path:
        sys.path.insert(0, _HERE)
    import autorig  # noqa: E402  (needs grpcio + protobuf in Blender's Python)
    return autorig


class AutorigPreferences(bpy.types.AddonPreferences):
    bl_idname = __name__
    address: bpy.props.StringProperty(name="Server", default="127.0.0.1:50051",
                                      description="rig-server address, host:port")
    token: bpy.props.StringProperty(name="Token", default="", subtype="PASSWORD",
                                    description="bearer token, when the server asks for one")
    timeout: bpy.props.FloatProperty(name="Timeout (s)", default=120.0, min=1.0)

    def draw(self, context):
        for name in ("address", "token", "timeout"):
            self.layout.prop(self, name)


def mesh_arrays(obj):
    """Object-space vertices (V, 3) and triangles (F, 3) of the object's own mesh data."""
    import numpy as np
    me = obj.data
    co = np.empty(len(me.vertices) * 3, dtype=np.float32)
    me.vertices.foreach_get("co", co)
    me.calc_loop_triangles()
    tri = np.empty(len(me.loop_triangles) * 3, dtype=np.int32)
    me.loop_triangles.foreach_get("vertices", tri)
    return co.reshape(-1, 3), tri.reshape(-1, 3)


def build_armature(obj, rig):
    """An armature object parented to `obj` with the rig's bones in obj's space."""
    import numpy as np
    data = bpy.data.armatures.new(obj.name + ".autorig")
    arm = bpy.data.objects.new(obj.name + ".autorig", data)
    for collection in obj.users_collection:
        collection.objects.link(arm)
    arm.parent = obj
    arm.matrix_parent_inverse.identity()
    children = {j: [c for c, p in enumerate(rig.parents) if p == j] for j in range(len(rig.parents))}
    scale = float(np.linalg.norm(rig.joints.max(axis=0) - rig.joints.min(axis=0))) or 1.0
    view_layer = bpy.context.view_layer
    previous = view_layer.objects.active
    view_layer.objects.active = arm
    bpy.ops.object.mode_set(mode="EDIT")
    bones = []
    for j, name in enumerate(rig.joint_names):
        b = data.edit_bones.new(name)
        head = rig.joints[j]
        if children[j]:
            tail = rig.joints[children[j][0]]
        else:  # a leaf: continue the parent's direction
            p = rig.parents[j]
            d = head - rig.joints[p] if p >= 0 else np.array([0, 0, 1], np.float32)
            tail = head + d / (np.linalg.norm(d) or 1.0) * 0.05 * scale
        if np.linalg.norm(tail - head) < 1e-4 * scale:
            tail = head + np.array([0, 0, 0.02 * scale], np.float32)
        b.head, b.tail = head.tolist(), tail.tolist()
        bones.append(b)
    for j, p in enumerate(rig.parents):
        if p >= 0:
            bones[j].parent = bones[p]
    bpy.ops.object.mode_set(mode="OBJECT")
    view_layer.objects.active = previous
    return arm


def apply_weights(obj, rig):
    """One vertex group per joint (an existing group of that name is emptied first)."""
    import numpy as np
    all_vertices = list(range(len(obj.data.vertices)))
    for j, name in enumerate(rig.joint_names):
        group = obj.vertex_groups.get(name) or obj.vertex_groups.new(name=name)
        group.remove(all_vertices)
        column = rig.skin[:, j]
        for v in np.nonzero(column > 0)[0]:
            group.add([int(v)], float(column[v]), "REPLACE")


def rig_object(obj, prefs):
    autorig = _client_module()
    vertices, faces = mesh_arrays(obj)
    with autorig.Client(prefs.address, token=prefs.token or None, timeout=prefs.timeout) as client:
        rig = client.predict(vertices, faces, top_k=4, request_id="blender-" + obj.name[:100])
    arm = build_armature(obj, rig)
    apply_weights(obj, rig)
    mod = obj.modifiers.new(name="autorig", type="ARMATURE")
    mod.object = arm
    mod.use_vertex_groups = True
    return arm, rig


class AUTORIG_OT_rig_selected(bpy.types.Operator):
    """Rig the active mesh object with rig-server"""
    bl_idname = "autorig.rig_selected"
    bl_label = "Rig selected mesh"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        return context.active_object is not None and context.active_object.type == "MESH" and context.mode == "OBJECT"

    def execute(self, context):
        prefs = context.preferences.addons[__name__].preferences
        obj = context.active_object
        try:
            arm, rig = rig_object(obj, prefs)
        except ImportError as e:
            self.report({"ERROR"}, f"autorig needs grpcio and protobuf in Blender's Python ({e})")
            return {"CANCELLED"}
        except Exception as e:  # the server's message (autorig.RpcError) or a mesh problem
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        for w in rig.warnings:
            self.report({"WARNING"}, w)
        self.report({"INFO"}, f"{obj.name}: {len(rig.joint_names)} bones ({rig.skeleton_model})")
        return {"FINISHED"}


class AUTORIG_PT_panel(bpy.types.Panel):
    bl_label = "autorig"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "autorig"

    def draw(self, context):
        prefs = context.preferences.addons[__name__].preferences
        self.layout.label(text=f"Server: {prefs.address}")
        self.layout.operator(AUTORIG_OT_rig_selected.bl_idname)


_classes = (AutorigPreferences, AUTORIG_OT_rig_selected, AUTORIG_PT_panel)


def register():
    for c in _classes:
        bpy.utils.register_class(c)


def unregister():
    for c in reversed(_classes):
        bpy.utils.unregister_class(c)
