"""Minimal safetensors writer and reader (no dependency on the `safetensors` package).

Format (https://github.com/huggingface/safetensors): an 8-byte little-endian header length N, N bytes of
JSON header {name: {"dtype", "shape", "data_offsets": [begin, end]}, "__metadata__": {str: str}}, then the
data buffer; offsets are relative to the start of the buffer. The header is padded with spaces so the data
buffer starts at a multiple of 8 bytes.

Tensors are given as numpy arrays (or torch tensors, converted with .numpy()). Supported dtypes:
F32, F64, F16, BF16 (written from float32 input with round-to-nearest-even), I64, I32, U8, I8.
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
_ST_TO_NP["BF16"] = np.dtype(np.uint16)  # raw bits; converted to float32 by the reader


def float32_to_bf16_bits(x):
    """float32 array -> uint16 bfloat16 bit patterns, round to nearest even (NaN kept quiet)."""
    bits = np.ascontiguousarray(x, dtype=np.float32).view(np.uint32).astype(np.uint64)
    rounding = ((bits >> 16) & 1) + 0x7FFF
    out = ((bits + rounding) >> 16).astype(np.uint16)
    nan = np.isnan(np.asarray(x, dtype=np.float32))
    out[nan] = ((bits[nan] >> 16) | 0x40).astype(np.uint16)
    return out


def bf16_bits_to_float32(b):
    """uint16 bfloat16 bit patterns -> float32 array."""
    return (np.asarray(b, dtype=np.uint16).astype(np.uint32) << 16).view(np.float32)


def _as_numpy(t):
    if hasattr(t, "detach"):  # torch tensor
        t = t.detach().cpu().contiguous().numpy()
    return np.asarray(t)


def save_file(path, tensors, metadata=None, dtypes=None):
    """Writes `tensors` (dict name -> array, kept in insertion order) to `path`.

    dtypes: optional dict name -> "F16" / "BF16" to store a float array in that dtype (converted from
    float32 here); otherwise the dtype follows the numpy dtype (see _NP_TO_ST).
    metadata: optional dict of str -> str stored as "__metadata__".
    """
    dtypes = dtypes or {}
    header = {}
    chunks = []
    offset = 0
    for name, value in tensors.items():
        arr = _as_numpy(value)
        want = dtypes.get(name)
        if want == "F16":
            arr = arr.astype(np.float16)
            st = "F16"
        elif want == "BF16":
            arr = float32_to_bf16_bits(arr.astype(np.float32))
            st = "BF16"
        else:
            if want is not None and want != _NP_TO_ST.get(arr.dtype):
                arr = arr.astype(_ST_TO_NP[want])
            if arr.dtype not in _NP_TO_ST:
                raise ValueError(f"{name}: unsupported dtype {arr.dtype}")
            st = _NP_TO_ST[arr.dtype]
        data = np.ascontiguousarray(arr).astype(arr.dtype.newbyteorder("<"), copy=False).tobytes()
        header[name] = {"dtype": st, "shape": [int(s) for s in arr.shape],
                        "data_offsets": [offset, offset + len(data)]}
        chunks.append(data)
        offset += len(data)
    if metadata:
        header["__metadata__"] = {str(k): str(v) for k, v in metadata.items()}
    hjson = json.dumps(header, separators=(",", ":")).encode("utf-8")
    hjson += b" " * ((8 - len(hjson) % 8) % 8)
    with open(path, "wb") as f:
        f.write(struct.pack("<Q", len(hjson)))
        f.write(hjson)
        for c in chunks:
            f.write(c)


def load_file(path, convert_float=True):
    """Reads a safetensors file -> (dict name -> numpy array, metadata dict).

    With convert_float, F16 and BF16 tensors come back as float32 (F64 stays float64).
    """
    with open(path, "rb") as f:
        buf = f.read()
    if len(buf) < 8:
        raise ValueError(f"{path}: file too short")
    (n,) = struct.unpack("<Q", buf[:8])
    if 8 + n > len(buf):
        raise ValueError(f"{path}: header length {n} exceeds file")
    header = json.loads(buf[8:8 + n].decode("utf-8"))
    data = memoryview(buf)[8 + n:]
    metadata = header.pop("__metadata__", {}) or {}
    out = {}
    for name, info in header.items():
        b, e = info["data_offsets"]
        dt = _ST_TO_NP[info["dtype"]].newbyteorder("<")
        shape = tuple(info["shape"])
        count = int(np.prod(shape)) if shape else 1
        if e - b != count * dt.itemsize or e > len(data):
            raise ValueError(f"{path}: tensor {name}: bad data_offsets {b},{e}")
        arr = np.frombuffer(data[b:e], dtype=dt, count=count).reshape(shape).copy()
        if info["dtype"] == "BF16":
            arr = bf16_bits_to_float32(arr) if convert_float else arr
        elif info["dtype"] == "F16" and convert_float:
            arr = arr.astype(np.float32)
        out[name] = arr
    return out, metadata


def _read_header(f):
    """The open file's JSON header and its length in bytes."""
    (n,) = struct.unpack("<Q", f.read(8))
    return json.loads(f.read(n).decode("utf-8")), n


def load_metadata(path):
    """The "__metadata__" dict of a safetensors file, reading only its header (e.g. a multi-GB cache's)."""
    with open(path, "rb") as f:
        return _read_header(f)[0].get("__metadata__", {}) or {}


def load_rows(path, name, first, count):
    """Rows [first, first + count) of tensor `name` (U8, F16, F32 or F64, no conversion), reading only them:
    for slices of files too large to load whole (a feature cache, a dataset shard)."""
    with open(path, "rb") as f:
        header, n = _read_header(f)
        info = header[name]
        dt = _ST_TO_NP[info["dtype"]].newbyteorder("<")
        shape = info["shape"]
        row = int(np.prod(shape[1:])) * dt.itemsize
        if first < 0 or count < 0 or first + count > shape[0]:
            raise ValueError(f"{path}: {name}: rows {first}..{first + count} outside 0..{shape[0]}")
        f.seek(8 + n + info["data_offsets"][0] + first * row)
        return np.frombuffer(f.read(count * row), dtype=dt).reshape([count] + shape[1:])
