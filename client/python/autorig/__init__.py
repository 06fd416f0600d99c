"""autorig — the Python client of rig-server (proto/autorig/v1/rig_service.proto).

    import autorig
    client = autorig.Client("127.0.0.1:50051")
    rig = client.predict("hero.glb", return_glb=True)      # or predict(vertices, faces=...)
    rig.joints            # (22, 3) float32, the mesh's units
    rig.skin              # (V, 22) float32, rows sum to 1
    open("hero.rigged.glb", "wb").write(rig.glb)            # the file's own scene + the rig

    job = client.submit_train("avatars.zip", model="ptcnn-skeleton", epochs=10)
    for event in client.watch(job):                        # JobEvent messages until the end
        print(event)
    client.download(artifact_id, "best.ckpt")

The generated stubs (autorig.v1) are built from the protos by CMake (python3-grpc-tools);
the package needs Debian's python3-grpcio, python3-protobuf and python3-numpy.
"""

from autorig.client import Client, Prediction, RpcError, JOINT_NAMES

__all__ = ["Client", "Prediction", "RpcError", "JOINT_NAMES"]
