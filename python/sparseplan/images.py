"""Camera frames -> sparseplan.v1.Image, and a small PNG encoder (stdlib only).

An image argument of the client may be:
  - PNG or JPEG bytes (sent encoded; the server decodes and resizes them);
  - a path (str or os.PathLike) of a PNG or JPEG file;
  - a (height, width, 3) uint8 RGB numpy array, or nested lists of that shape (sent raw);
  - raw_image(data, width, height): height * width * 3 RGB bytes, row-major (sent raw);
  - a sparseplan.v1.Image message (sent as it is).
The server takes at most 4096 px a side and 16 MiB; the model resizes to its own image_size.
"""
import os
import struct
import zlib

from sparseplan._stubs import types_pb2
from sparseplan.errors import InvalidArgument

try:  # optional
    import numpy as _np
except ImportError:  # pragma: no cover
    _np = None

_PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
_JPEG_MAGIC = b"\xff\xd8\xff"


def raw_image(data, width, height):
    """An Image of raw RGB pixels: `data` is height * width * 3 bytes, row-major."""
    return types_pb2.Image(raw=types_pb2.RawImage(data=bytes(data), width=int(width), height=int(height),
                                                  channels=3))


def image_proto(image, field="image"):
    """The Image message of any accepted image form (see the module docstring).

    Raises InvalidArgument naming `field` for bytes that are neither PNG nor JPEG, arrays of the wrong
    shape or values outside 0..255; OSError for an unreadable path.
    """
    if isinstance(image, types_pb2.Image):
        out = types_pb2.Image()
        out.CopyFrom(image)
        return out
    if isinstance(image, (str, os.PathLike)):
        with open(image, "rb") as f:
            image = f.read()
    if isinstance(image, (bytes, bytearray, memoryview)):
        data = bytes(image)
        if data.startswith(_PNG_MAGIC) or data.startswith(_JPEG_MAGIC):
            return types_pb2.Image(encoded=data)
        raise InvalidArgument("%s: bytes are neither PNG nor JPEG (for raw pixels pass a (H, W, 3) array or "
                              "raw_image(data, width, height))" % field)
    if _np is not None and isinstance(image, _np.ndarray):
        if image.ndim != 3 or image.shape[2] != 3:
            raise InvalidArgument("%s: expected a (height, width, 3) RGB array, got shape %s" %
                                  (field, image.shape))
        if image.dtype != _np.uint8:
            if image.size and (image.min() < 0 or image.max() > 255):
                raise InvalidArgument("%s: pixel values outside 0..255 (dtype %s)" % (field, image.dtype))
            image = image.astype(_np.uint8)
        height, width = int(image.shape[0]), int(image.shape[1])
        return raw_image(_np.ascontiguousarray(image).tobytes(), width, height)
    if isinstance(image, (list, tuple)):
        return raw_image(*_nested_rgb(image, field))
    raise InvalidArgument("%s: unsupported image type %s" % (field, type(image).__name__))


def _nested_rgb(rows, field):
    """(bytes, width, height) of nested lists (height, width, 3) of ints in 0..255."""
    height = len(rows)
    width = len(rows[0]) if height else 0
    out = bytearray()
    for y, row in enumerate(rows):
        if len(row) != width:
            raise InvalidArgument("%s[%d]: %d pixels, row 0 has %d" % (field, y, len(row), width))
        for x, pixel in enumerate(row):
            if len(pixel) != 3:
                raise InvalidArgument("%s[%d][%d]: %d channels, expected 3 (RGB)" % (field, y, x, len(pixel)))
            for v in pixel:
                if not 0 <= v <= 255:
                    raise InvalidArgument("%s[%d][%d]: value %r outside 0..255" % (field, y, x, v))
            out.extend(int(v) for v in pixel)
    return bytes(out), width, height


def encode_png(data, width, height):
    """PNG bytes of raw RGB pixels (height * width * 3 bytes, row-major); stdlib zlib, no filtering."""
    data = bytes(data)
    if len(data) != width * height * 3:
        raise InvalidArgument("data: %d bytes, %dx%d RGB needs %d" % (len(data), width, height, width * height * 3))
    stride = width * 3
    scanlines = b"".join(b"\x00" + data[y * stride:(y + 1) * stride] for y in range(height))

    def chunk(kind, body):
        return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body) & 0xffffffff)

    header = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)  # 8-bit RGB
    return _PNG_MAGIC + chunk(b"IHDR", header) + chunk(b"IDAT", zlib.compress(scanlines, 6)) + chunk(b"IEND", b"")
