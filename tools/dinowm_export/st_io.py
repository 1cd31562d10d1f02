"""Minimal safetensors writer and reader for the exporter (numpy only; no `safetensors` package).

Layout (https://github.com/huggingface/safetensors): 8-byte little-endian header length N, N bytes of JSON
{name: {"dtype", "shape", "data_offsets": [begin, end]}, "__metadata__": {str: str}}, then the data buffer
(offsets relative to its start). The header is space-padded so the buffer starts at a multiple of 8.
"""

import json
import struct

import numpy as np

_NP_TO_ST = {
    np.dtype(np.float32): "F32",
    np.dtype(np.float64): "F64",
    np.dtype(np.float16): "F16",
    np.dtype(np.int64): "I64",
    np.dtype(np.int32): "I32",
    np.dtype(np.uint8): "U8",
    np.dtype(np.int8): "I8",
}
_ST_TO_NP = {v: k for k, v in _NP_TO_ST.items()}
_ST_TO_NP["BF16"] = np.dtype(np.uint16)  # raw bit patterns


def f32_to_bf16_bits(x):
    """float32 array -> uint16 bfloat16 bits, round to nearest even; NaN stays a (quiet) NaN."""
    x = np.ascontiguousarray(x, dtype=np.float32)
    bits = x.view(np.uint32).astype(np.uint64)
    out = ((bits + ((bits >> 16) & 1) + 0x7FFF) >> 16).astype(np.uint16)
    nan = np.isnan(x)
    out[nan] = ((bits[nan] >> 16) | 0x40).astype(np.uint16)
    return out


def bf16_bits_to_f32(b):
    return (np.asarray(b, dtype=np.uint16).astype(np.uint32) << 16).view(np.float32)


def save_file(path, tensors, dtype="F32", metadata=None):
    """Writes dict name -> float32 numpy array (insertion order) to `path`, stored as dtype F32/F16/BF16."""
    if dtype not in ("F32", "F16", "BF16"):
        raise ValueError(f"unsupported dtype {dtype}")
    header, offset, sizes = {}, 0, []
    for name, arr in tensors.items():
        arr = np.ascontiguousarray(arr, dtype=np.float32)
        nbytes = arr.size * (4 if dtype == "F32" else 2)
        header[name] = {"dtype": dtype, "shape": [int(s) for s in arr.shape],
                        "data_offsets": [offset, offset + nbytes]}
        sizes.append(nbytes)
        offset += nbytes
    if metadata:
        header["__metadata__"] = {str(k): str(v) for k, v in metadata.items()}
    hjson = json.dumps(header, separators=(",", ":")).encode("utf-8")
    hjson += b" " * ((8 - len(hjson) % 8) % 8)
    with open(path, "wb") as f:
        f.write(struct.pack("<Q", len(hjson)))
        f.write(hjson)
        for (name, arr), nbytes in zip(tensors.items(), sizes):
            arr = np.ascontiguousarray(arr, dtype=np.float32)
            if dtype == "F32":
                data = arr.astype("<f4", copy=False)
            elif dtype == "F16":
                data = arr.astype("<f2")
            else:
                data = f32_to_bf16_bits(arr).astype("<u2", copy=False)
            raw = data.tobytes()
            assert len(raw) == nbytes, name
            f.write(raw)


def load_file(path):
    """Reads a safetensors file -> (dict name -> numpy array (floats as float32), metadata dict)."""
    with open(path, "rb") as f:
        buf = f.read()
    if len(buf) < 8:
        raise ValueError(f"{path}: file too short for safetensors")
    (n,) = struct.unpack("<Q", buf[:8])
    if 8 + n > len(buf):
        raise ValueError(f"{path}: header length {n} exceeds the file")
    header = json.loads(buf[8:8 + n].decode("utf-8"))
    data = memoryview(buf)[8 + n:]
    metadata = header.pop("__metadata__", {}) or {}
    out = {}
    for name, info in header.items():
        if info["dtype"] not in _ST_TO_NP:
            raise ValueError(f"{path}: tensor {name}: unsupported dtype {info['dtype']}")
        b, e = info["data_offsets"]
        dt = _ST_TO_NP[info["dtype"]].newbyteorder("<")
        shape = tuple(info["shape"])
        count = int(np.prod(shape)) if shape else 1
        if e - b != count * dt.itemsize or e > len(data):
            raise ValueError(f"{path}: tensor {name}: bad data_offsets {b},{e}")
        arr = np.frombuffer(data[b:e], dtype=dt, count=count).reshape(shape)
        if info["dtype"] == "BF16":
            arr = bf16_bits_to_f32(arr)
        elif info["dtype"] in ("F16", "F64"):
            arr = arr.astype(np.float32)
        out[name] = arr.copy()
    return out, metadata
