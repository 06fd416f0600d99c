"""The Python client (client/python/autorig) against a live rig-server:
    python3 python_client_check.py ADDRESS MESH_FILE GLTF_FILE
predict from a file and from arrays, a .gltf packed by the client, a small training job
submitted, watched to its end, and its checkpoint downloaded.  Exit status 0 when every
check holds; each failure is printed."""
import json
import os
import sys
import tempfile

import numpy as np

import autorig

address, mesh_file, gltf_file = sys.argv[1:4]
failures = []


def check(ok, what):
    if not ok:
        failures.append(what)
        print("FAIL", what)


client = autorig.Client(address)
rig = client.predict(mesh_file, return_glb=True)
check(rig.joints.shape == (22, 3), f"joints shape {rig.joints.shape}")
check(rig.joint_names[0] == "hips" and rig.parents[0] == -1, "hips is the root")
check(rig.skin.shape[1] == 22 and np.allclose(rig.skin.sum(axis=1), 1, atol=1e-4), "skin rows sum to 1")
check(rig.glb[:4] == b"glTF", "a GLB came back")
check(rig.skeleton_model != "", "the skeleton model is named")

vertices = np.array([[x, y, z] for x in (-0.3, 0.3) for y in (0.0, 1.8) for z in (-0.2, 0.2)], np.float32)
faces = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                  [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]], np.int32)
boxed = client.predict(vertices, faces, top_k=22)
check(boxed.skin.shape == (8, 22), f"array skin shape {boxed.skin.shape}")

fbx = client.predict(mesh_file, return_glb=True, output_format="fbx")
check(fbx.fbx[:20] == b"Kaydara FBX Binary  " and not fbx.glb, "an FBX came back instead of the GLB")

packed = client.predict(gltf_file, return_glb=True)
check(packed.glb[:4] == b"glTF", "a .gltf with an external .bin is packed and rigged")

try:
    client.predict(np.zeros((3, 2)), faces)
    check(False, "bad arrays are refused")
except ValueError:
    pass
try:
    client.predict(vertices, np.array([[0, 1, 99]]))
    check(False, "a face index out of range is an error")
except autorig.RpcError as e:
    check(e.code.name == "INVALID_ARGUMENT", f"out-of-range face: {e.code.name}")

config = {"data": {"max_files": 4, "validation_fraction": 0.25, "points": 256, "vertex_samples": 128},
          "model": {"stem": 16, "local1": 32, "local2": 32, "npoint1": 128, "npoint2": 64, "nsample": 8,
                    "heads": 2, "head_hidden": 64, "fuse": 64},
          "validation": {"batch_size": 2, "max_vertices": 512, "vertex_loss_poses": 1},
          "steps_per_epoch": 2, "tensorboard": False}
job = client.submit_train(model="ptcnn-skeleton", config_json=json.dumps(config), epochs=1, batch_size=2,
                          learning_rate=1e-3, seed=3)
kinds, checkpoint, states = [], None, []
for event in client.watch(job, timeout=600):
    kind = event.WhichOneof("kind")
    kinds.append(kind)
    if kind == "state":
        states.append(autorig.v1.rig_service_pb2.JobState.Name(event.state.state))
    if kind == "checkpoint":
        checkpoint = event.checkpoint.artifact.id
check(states[-1:] == ["JOB_STATE_SUCCEEDED"], f"job states {states}")
check("metrics" in kinds and checkpoint, f"events {sorted(set(kinds))}")
if checkpoint:
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "job.ckpt")
        artifact = client.download(checkpoint, path)
        check(os.path.getsize(path) == artifact.bytes > 0, "the checkpoint downloaded whole")
check(any(m.id.startswith(job) for m in client.models()), "the trained model is listed")
client.close()
print("python client:", "ok" if not failures else f"{len(failures)} failures")
sys.exit(1 if failures else 0)
