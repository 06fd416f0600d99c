"""A .gltf and the files it names in its folder as one GLB, so the server (which cannot see
the folder) gets everything: buffers become one BIN chunk, images become bufferViews.
Paths outside the folder are refused, as rig-server's own reader refuses them."""

import json
import os
import struct
import urllib.parse

_MIME = {".png": "image/png", ".jpg": "image/jpeg", ".jpeg": "image/jpeg", ".webp": "image/webp",
         ".ktx2": "image/ktx2"}


def _inside(folder, uri):
    rel = urllib.parse.unquote(uri)
    if rel.startswith("/") or "\\" in rel or ":" in rel or ".." in rel.split("/"):
        raise ValueError(f"{uri!r} is not a relative path inside the glTF's folder")
    return os.path.join(folder, rel)


def _pad(data, fill):
    return data + fill * (-len(data) % 4)


def pack_gltf(path):
    """The GLB bytes of the .gltf at `path` with its external buffers and images embedded."""
    folder = os.path.dirname(os.path.abspath(path))
    with open(path, "rb") as f:
        doc = json.load(f)
    buffers = []
    for b in doc.get("buffers", []):
        uri = b.get("uri")
        if uri is None:
            raise ValueError("a .gltf buffer without uri has no data")
        if uri.startswith("data:"):
            import base64
            buffers.append(base64.b64decode(uri.split(",", 1)[1]))
        else:
            with open(_inside(folder, uri), "rb") as f:
                buffers.append(f.read())
    bin_chunk = bytearray()
    views = []
    for v in doc.get("bufferViews", []):
        start = v.get("byteOffset", 0)
        data = buffers[v["buffer"]][start:start + v["byteLength"]]
        bin_chunk += b"\0" * (-len(bin_chunk) % 16)
        view = dict(v, buffer=0, byteOffset=len(bin_chunk))
        bin_chunk += data
        views.append(view)
    for image in doc.get("images", []):
        uri = image.get("uri")
        if uri is None or uri.startswith("data:"):
            continue
        file = _inside(folder, uri)
        mime = _MIME.get(os.path.splitext(file)[1].lower())
        if mime is None or not os.path.isfile(file):
            continue  # stays an external reference, as rig-server keeps it
        with open(file, "rb") as f:
            data = f.read()
        bin_chunk += b"\0" * (-len(bin_chunk) % 16)
        views.append({"buffer": 0, "byteOffset": len(bin_chunk), "byteLength": len(data)})
        bin_chunk += data
        del image["uri"]
        image["bufferView"] = len(views) - 1
        image["mimeType"] = mime
    doc["bufferViews"] = views
    doc["buffers"] = [{"byteLength": len(bin_chunk)}] if bin_chunk else []
    if not doc["buffers"]:
        del doc["buffers"]
    text = _pad(json.dumps(doc, separators=(",", ":")).encode(), b" ")
    binary = _pad(bytes(bin_chunk), b"\0")
    total = 12 + 8 + len(text) + (8 + len(binary) if binary else 0)
    out = struct.pack("<III", 0x46546C67, 2, total) + struct.pack("<II", len(text), 0x4E4F534A) + text
    if binary:
        out += struct.pack("<II", len(binary), 0x004E4942) + binary
    return out
