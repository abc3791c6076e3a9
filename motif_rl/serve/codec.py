"""The wire format of ``motif-rl serve``: msgpack, with numpy arrays as tagged maps.

    array  ->  {"__ndarray__": 1, "dtype": "float32", "shape": [16, 8], "bytes": <raw, C order,
               little-endian>}

Everything else is plain msgpack (str keys, str / int / float / bool / None / list / map).
numpy scalars travel as Python numbers. Only the dtypes of :data:`DTYPES` decode (no object
arrays, nothing that runs code), and ``bytes`` must hold exactly ``prod(shape) * itemsize``
bytes. Any client that speaks msgpack can build these maps; no msgpack-numpy needed.
"""

from __future__ import annotations

import math

import msgpack
import numpy as np

ARRAY_TAG = "__ndarray__"
# dtype names a message may carry (numpy's names; all little-endian on the wire)
DTYPES = (
    "bool",
    "uint8",
    "int8",
    "uint16",
    "int16",
    "uint32",
    "int32",
    "uint64",
    "int64",
    "float16",
    "float32",
    "float64",
)


class CodecError(ValueError):
    """A message that is not msgpack, or an array map that does not describe an array."""


def _encode_default(obj):
    if isinstance(obj, np.ndarray):
        if obj.dtype.name not in DTYPES:
            raise TypeError(
                f"cannot send a numpy array of dtype {obj.dtype}: use one of {', '.join(DTYPES)}"
            )
        # (ascontiguousarray would turn a 0-d array into a 1-d one)
        arr = obj.astype(obj.dtype.newbyteorder("<"), order="C", copy=False)
        return {
            ARRAY_TAG: 1,
            "dtype": obj.dtype.name,
            "shape": list(arr.shape),
            "bytes": arr.tobytes(),
        }
    if isinstance(obj, np.generic):
        return obj.item()
    raise TypeError(f"cannot encode {type(obj).__name__} in a motif-rl serve message")


def _decode_array(d: dict) -> np.ndarray:
    dtype, shape, raw = d.get("dtype"), d.get("shape"), d.get("bytes")
    if dtype not in DTYPES:
        raise CodecError(f"array dtype {dtype!r} is not allowed; use one of {', '.join(DTYPES)}")
    if not isinstance(shape, (list, tuple)) or not all(
        isinstance(n, int) and n >= 0 for n in shape
    ):
        raise CodecError(f"array shape must be a list of non-negative ints, got {shape!r}")
    if not isinstance(raw, bytes):
        raise CodecError(f"array 'bytes' must be msgpack bin, got {type(raw).__name__}")
    dt = np.dtype(dtype).newbyteorder("<")
    need = math.prod(shape) * dt.itemsize
    if len(raw) != need:
        raise CodecError(
            f"array of dtype {dtype} and shape {list(shape)} needs {need} bytes, got {len(raw)}"
        )
    return np.frombuffer(raw, dtype=dt).reshape(shape).astype(dtype, copy=True)


def _decode_hook(d: dict):
    return _decode_array(d) if ARRAY_TAG in d else d


def encode(obj) -> bytes:
    """msgpack bytes of ``obj`` (dicts, lists, scalars, strings, numpy arrays)."""
    return msgpack.packb(obj, default=_encode_default, use_bin_type=True)


def decode(data: bytes):
    """The object of :func:`encode`'s bytes; :class:`CodecError` for anything else."""
    try:
        return msgpack.unpackb(data, object_hook=_decode_hook, raw=False, strict_map_key=True)
    except CodecError:
        raise
    except Exception as err:  # msgpack raises several types (ExtraData, FormatError, ValueError)
        why = f"{type(err).__name__}: {err}" if str(err) else type(err).__name__
        raise CodecError(
            f"the message is not valid msgpack ({why}); encode it with "
            "motif_rl.serve.codec.encode (or any msgpack library, arrays as "
            f"{{{ARRAY_TAG!r}: 1, 'dtype', 'shape', 'bytes'}})"
        ) from None
