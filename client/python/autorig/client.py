"""Client: one channel to rig-server, the calls a studio's tooling makes."""

import os
import uuid

import grpc
import numpy as np

from autorig.gltf_pack import pack_gltf
from autorig.v1 import rig_service_pb2 as pb
from autorig.v1 import rig_service_pb2_grpc as rpc

# The 22 joints in the server's order (DESIGN.md "The skeleton"; VRM names).
JOINT_NAMES = ("hips", "spine", "chest", "upperChest", "neck", "head",
               "leftShoulder", "leftUpperArm", "leftLowerArm", "leftHand",
               "rightShoulder", "rightUpperArm", "rightLowerArm", "rightHand",
               "leftUpperLeg", "leftLowerLeg", "leftFoot", "leftToes",
               "rightUpperLeg", "rightLowerLeg", "rightFoot", "rightToes")

_MAX_MESSAGE = 256 << 20
_CHUNK = 1 << 20
_NAMING = {"vrm": pb.JOINT_NAMING_VRM, "mixamo": pb.JOINT_NAMING_MIXAMO}


class RpcError(RuntimeError):
    """A failed call: `code` is the grpc.StatusCode, the message the server's."""

    def __init__(self, call, error):
        self.code = error.code()
        self.details = error.details()
        super().__init__(f"{call}: {self.code.name}: {self.details}")


class Prediction:
    """A rig: joints (22, 3), parents (22,), joint_names, skin (V, 22) dense, glb bytes."""

    def __init__(self, response):
        self.response = response
        self.joints = np.asarray(response.joints, dtype=np.float32).reshape(-1, 3)
        self.parents = list(response.parents)
        self.joint_names = list(response.joint_names)
        s = response.skin
        self.skin = np.zeros((s.vertex_count, len(self.joint_names) or 22), dtype=np.float32)
        if s.vertex_count and s.k:
            joints = np.asarray(s.joints, dtype=np.int64).reshape(s.vertex_count, s.k)
            weights = np.asarray(s.weights, dtype=np.float32).reshape(s.vertex_count, s.k)
            np.add.at(self.skin, (np.repeat(np.arange(s.vertex_count), s.k), joints.ravel()), weights.ravel())
        self.glb = response.glb
        self.fbx = response.fbx
        self.warnings = list(response.warnings)
        self.skeleton_model = response.model.skeleton_model_id
        self.skin_model = response.model.skin_model_id


class Client:
    """rig-server at `address` ("host:port"); `token` a bearer token when the server asks
    for one; `tls_ca` a PEM file for TLS; `timeout` seconds per call."""

    def __init__(self, address="127.0.0.1:50051", token=None, timeout=120.0, tls_ca=None):
        options = [("grpc.max_receive_message_length", _MAX_MESSAGE),
                   ("grpc.max_send_message_length", _MAX_MESSAGE)]
        if tls_ca:
            with open(tls_ca, "rb") as f:
                creds = grpc.ssl_channel_credentials(f.read())
            self._channel = grpc.secure_channel(address, creds, options)
        else:
            self._channel = grpc.insecure_channel(address, options)
        self._stub = rpc.RigServiceStub(self._channel)
        self._metadata = [("authorization", f"Bearer {token}")] if token else []
        self.timeout = timeout

    def close(self):
        self._channel.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def _call(self, name, request, timeout=None):
        try:
            return getattr(self._stub, name)(request, timeout=timeout or self.timeout, metadata=self._metadata)
        except grpc.RpcError as e:
            raise RpcError(name, e) from None

    # -- prediction -------------------------------------------------------------------

    def predict(self, mesh, faces=None, *, return_glb=False, naming="vrm", influences=4, top_k=4, seed=0,
                joints=None, png_textures=False, vrm=False, output_format="glb", request_id=""):
        """Rigs a mesh file (path: GLB/glTF/VRM/FBX/OBJ/…; a .gltf is packed with the files it
        names) or arrays (`mesh` (V, 3) vertices, `faces` (F, 3)).  `joints` (22, 3): your own
        skeleton, only the skin is predicted.  With return_glb the Prediction's glb is the
        rigged file (for a glTF-family input, that file's own scene; a VRM 1.0 with vrm);
        output_format="fbx" puts an FBX of the merged mesh in .fbx instead."""
        request = pb.PredictRequest(request_id=request_id)
        if isinstance(mesh, (str, os.PathLike)):
            path = os.fspath(mesh)
            if path.lower().endswith(".gltf"):
                request.mesh.file.data = pack_gltf(path)
                request.mesh.file.format_hint = os.path.splitext(os.path.basename(path))[0] + ".glb"
            else:
                with open(path, "rb") as f:
                    request.mesh.file.data = f.read()
                request.mesh.file.format_hint = os.path.basename(path)
        else:
            vertices = np.asarray(mesh, dtype=np.float32)
            if vertices.ndim != 2 or vertices.shape[1] != 3:
                raise ValueError(f"vertices must be (V, 3), not {vertices.shape}")
            if faces is None:
                raise ValueError("arrays need faces (F, 3)")
            tri = np.asarray(faces, dtype=np.int32)
            if tri.ndim != 2 or tri.shape[1] != 3:
                raise ValueError(f"faces must be (F, 3), not {tri.shape}")
            request.mesh.arrays.vertices.extend(vertices.ravel().tolist())
            request.mesh.arrays.faces.extend(tri.ravel().tolist())
        if joints is not None:
            j = np.asarray(joints, dtype=np.float32)
            if j.shape != (22, 3):
                raise ValueError(f"joints must be (22, 3), not {j.shape}")
            request.joints.extend(j.ravel().tolist())
        if naming not in _NAMING:
            raise ValueError(f"naming must be one of {sorted(_NAMING)}")
        o = request.options
        o.return_glb, o.naming, o.glb_influences, o.skin_top_k, o.seed = (
            return_glb, _NAMING[naming], influences, top_k, seed)
        o.png_texture_fallback = png_textures
        o.vrm = vrm
        if output_format not in ("glb", "fbx"):
            raise ValueError("output_format must be 'glb' or 'fbx'")
        o.output_format = pb.OUTPUT_FORMAT_FBX if output_format == "fbx" else pb.OUTPUT_FORMAT_GLB
        return Prediction(self._call("Predict", request))

    # -- jobs -------------------------------------------------------------------------

    def upload(self, path):
        """Uploads a dataset (a zip of characters, or one file); returns its Artifact."""
        size = os.path.getsize(path)

        def parts():
            yield pb.UploadDatasetRequest(header=pb.DatasetHeader(name=os.path.basename(path), total_bytes=size))
            with open(path, "rb") as f:
                while chunk := f.read(_CHUNK):
                    yield pb.UploadDatasetRequest(chunk=chunk)

        return self._call("UploadDataset", parts(), timeout=max(self.timeout, 600)).artifact

    def submit_train(self, dataset=None, *, model="ptcnn-skeleton", config_json="", epochs=0, batch_size=0,
                     learning_rate=0.0, seed=0, idempotency_key=None):
        """Submits a training job; `dataset` a path (uploaded first), an artifact id, or None
        (the server's default data).  Returns the job id."""
        dataset_id = ""
        if dataset is not None:
            dataset_id = self.upload(dataset).id if os.path.exists(os.fspath(dataset)) else str(dataset)
        spec = pb.JobSpec(train=pb.TrainJobSpec(model=model, dataset_id=dataset_id, config_json=config_json,
                                                epochs=epochs, batch_size=batch_size,
                                                learning_rate=learning_rate, seed=seed))
        request = pb.SubmitJobRequest(idempotency_key=idempotency_key or uuid.uuid4().hex, spec=spec)
        return self._call("SubmitJob", request).job_id

    def job(self, job_id):
        return self._call("GetJob", pb.GetJobRequest(job_id=job_id))

    def cancel(self, job_id):
        return self._call("CancelJob", pb.CancelJobRequest(job_id=job_id))

    def watch(self, job_id, after_sequence=0, timeout=None):
        """The job's events (JobEvent messages) from after_sequence on, until it ends."""
        try:
            for event in self._stub.WatchJob(pb.WatchJobRequest(job_id=job_id, after_sequence=after_sequence),
                                             timeout=timeout, metadata=self._metadata):
                yield event
        except grpc.RpcError as e:
            raise RpcError("WatchJob", e) from None

    def download(self, artifact_id, path):
        """Writes an artifact (checkpoint, result archive) to `path`; returns its Artifact."""
        artifact = None
        tmp = path + ".part"
        try:
            with open(tmp, "wb") as f:
                for chunk in self._stub.DownloadArtifact(pb.DownloadArtifactRequest(artifact_id=artifact_id),
                                                         timeout=max(self.timeout, 600), metadata=self._metadata):
                    if chunk.HasField("artifact"):
                        artifact = chunk.artifact
                    f.write(chunk.data)
        except grpc.RpcError as e:
            os.remove(tmp)
            raise RpcError("DownloadArtifact", e) from None
        os.replace(tmp, path)
        return artifact

    def models(self):
        return list(self._call("ListModels", pb.ListModelsRequest()).models)
