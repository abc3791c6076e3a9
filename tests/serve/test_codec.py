"""motif_rl.serve.codec: numpy arrays survive msgpack exactly; anything else is a CodecError."""

import msgpack
import numpy as np
import pytest

from motif_rl.serve.codec import ARRAY_TAG, DTYPES, CodecError, decode, encode


@pytest.mark.parametrize("dtype", DTYPES)
@pytest.mark.parametrize("shape", [(), (0,), (5,), (3, 4), (2, 3, 4)])
def test_every_dtype_and_shape_round_trips(dtype, shape):
    rng = np.random.default_rng(0)
    arr = np.asarray(rng.standard_normal(shape) * 50).astype(dtype)
    back = decode(encode({"x": arr}))["x"]
    assert back.dtype == np.dtype(dtype) and back.shape == shape
    np.testing.assert_array_equal(back, arr)
    assert back.flags.writeable  # a copy, not a view of the message


def test_non_contiguous_big_endian_and_nested_values():
    a = np.arange(12, dtype=np.float32).reshape(3, 4).T  # Fortran order view
    b = np.arange(5, dtype=">i8")  # big-endian
    msg = {"obs": {"a": a, "b": b, "n": np.float32(1.5), "s": "text", "l": [1, None, True]}}
    back = decode(encode(msg))
    np.testing.assert_array_equal(back["obs"]["a"], a)
    np.testing.assert_array_equal(back["obs"]["b"], b)
    assert back["obs"]["b"].dtype == np.int64
    assert (
        back["obs"]["n"] == 1.5
        and back["obs"]["s"] == "text"
        and back["obs"]["l"] == [1, None, True]
    )


def test_an_array_map_is_plain_msgpack_any_client_can_write():
    raw = np.array([1.0, 2.0], np.float32).tobytes()
    wire = msgpack.packb({ARRAY_TAG: 1, "dtype": "float32", "shape": [2], "bytes": raw})
    np.testing.assert_array_equal(decode(wire), [1.0, 2.0])


@pytest.mark.parametrize(
    "bad, match",
    [
        ({ARRAY_TAG: 1, "dtype": "object", "shape": [1], "bytes": b"x"}, "not allowed"),
        ({ARRAY_TAG: 1, "dtype": "float32", "shape": [3], "bytes": b"\0" * 8}, "needs 12 bytes"),
        ({ARRAY_TAG: 1, "dtype": "float32", "shape": [-1], "bytes": b""}, "non-negative"),
        ({ARRAY_TAG: 1, "dtype": "float32", "shape": [1], "bytes": "abcd"}, "msgpack bin"),
    ],
)
def test_bad_array_maps_are_refused(bad, match):
    with pytest.raises(CodecError, match=match):
        decode(msgpack.packb(bad, use_bin_type=True))


def test_garbage_and_unencodable_values():
    with pytest.raises(CodecError, match="not valid msgpack"):
        decode(b"\xc1 this is not msgpack")
    with pytest.raises(CodecError, match="not valid msgpack"):
        decode(encode({"a": 1}) + b"trailing")
    with pytest.raises(TypeError, match="dtype object"):
        encode({"x": np.array([object()])})
    with pytest.raises(TypeError, match="cannot encode set"):
        encode({"x": {1, 2}})
