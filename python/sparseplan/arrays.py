"""Float arrays: numpy arrays or nested lists <-> sparseplan.v1.FloatArray (shape + row-major values).

numpy is optional. Without it, inputs are nested sequences of numbers (rectangular) and outputs are
nested lists; with it, any array-like numpy accepts works as input too, and to_numpy() gives arrays.
Shapes in docstrings use the axis letters of the protos: K candidates, T actions, A action_dim.
"""
import numbers

from sparseplan._stubs import types_pb2
from sparseplan.errors import InvalidArgument

try:  # optional
    import numpy as _np
except ImportError:  # pragma: no cover - exercised on machines without numpy
    _np = None


def has_numpy():
    """True when numpy can be imported (to_numpy() and numpy inputs work)."""
    return _np is not None


def _is_numpy(value):
    return _np is not None and isinstance(value, (_np.ndarray, _np.generic))


def _flatten(value, field):
    """(shape, flat values) of a rectangular nested sequence of numbers; InvalidArgument otherwise."""
    if isinstance(value, numbers.Real) and not isinstance(value, bool):
        return [], [float(value)]
    if isinstance(value, (str, bytes)) or not hasattr(value, "__len__"):
        raise InvalidArgument("%s: expected numbers or (nested) sequences of numbers, got %s" %
                              (field, type(value).__name__))
    items = list(value)
    if not items:
        return [0], []
    shapes, flat = [], []
    for i, item in enumerate(items):
        shape, values = _flatten(item, "%s[%d]" % (field, i))
        shapes.append(shape)
        flat.extend(values)
    if any(s != shapes[0] for s in shapes):
        raise InvalidArgument("%s: ragged nested sequence (rows of shapes %s and %s)" %
                              (field, shapes[0], next(s for s in shapes if s != shapes[0])))
    return [len(items)] + shapes[0], flat


def float_array(value, field, ndim=None):
    """The FloatArray of `value`: a FloatArray (copied), a numpy array, or nested sequences of numbers.

    `field` names the argument in errors; with `ndim`, the array must have that many dimensions.
    Raises InvalidArgument naming `field` for ragged input, non-numbers or the wrong rank.
    """
    if isinstance(value, types_pb2.FloatArray):
        out = types_pb2.FloatArray()
        out.CopyFrom(value)
        shape = list(out.shape)
    elif _is_numpy(value) or (_np is not None and hasattr(value, "__array__")):
        array = _np.asarray(value, dtype=_np.float32)
        shape = list(array.shape)
        out = types_pb2.FloatArray(shape=shape, values=array.ravel().tolist())
    else:
        shape, values = _flatten(value, field)
        out = types_pb2.FloatArray(shape=shape, values=values)
    if ndim is not None and len(shape) != ndim:
        raise InvalidArgument("%s: expected a %d-d array, got shape %s" % (field, ndim, tuple(shape)))
    return out


def float_list(value, field):
    """A flat list of floats from a 1-d sequence or array (proprio, one action); InvalidArgument otherwise."""
    if value is None:
        return []
    array = float_array(value, field, ndim=1)
    return list(array.values)


def to_nested(array):
    """The values of a FloatArray as nested lists of its shape (a 0-d array: a float)."""
    values = list(array.values)
    shape = list(array.shape)
    if not shape:
        return values[0] if values else 0.0

    def build(offset, dims):
        if len(dims) == 1:
            return values[offset:offset + dims[0]]
        step = 1
        for d in dims[1:]:
            step *= d
        return [build(offset + i * step, dims[1:]) for i in range(dims[0])]

    return build(0, shape)


def to_numpy(array):
    """A FloatArray (or nested lists) as a float32 numpy array. REQUIRES: numpy (ImportError otherwise)."""
    if _np is None:
        raise ImportError("sparseplan: numpy is not installed (apt-get install python3-numpy)")
    if isinstance(array, types_pb2.FloatArray):
        return _np.asarray(array.values, dtype=_np.float32).reshape(tuple(array.shape))
    return _np.asarray(array, dtype=_np.float32)
