"""Codec: exact round trips of every schema, zero-copy views, and clear errors for bad payloads."""

from __future__ import annotations

import numpy as np
import pytest

from schemas import Image, Imu, PointCloud, Pose, SchemaError, all_schemas
from schemas.registry import lookup
from tests.fixtures.messages import examples
from umi3d.runtime.codec import decode, encode, pack, unpack


def test_examples_cover_every_schema() -> None:
    assert {type(m).schema_id() for m in examples()} == set(all_schemas())


@pytest.mark.parametrize("msg", examples(), ids=lambda m: type(m).__name__)
def test_round_trip_is_exact(msg) -> None:
    enc = encode(msg)
    back = decode(enc.schema_id, enc.meta, enc.payload, type(msg))
    assert back.same_as(msg)
    assert unpack(pack(msg)).same_as(msg)


def test_arrays_are_views_into_the_payload() -> None:
    cloud = next(m for m in examples() if isinstance(m, PointCloud))
    enc = encode(cloud)
    back = decode(enc.schema_id, enc.meta, enc.payload, PointCloud)
    raw = np.frombuffer(enc.payload, np.uint8)
    for name in PointCloud.ARRAYS:
        assert np.shares_memory(getattr(back, name), raw), name  # np.frombuffer views, no copy
    assert back.xyz.ctypes.data % 8 == 0 and back.t_offset_ns.ctypes.data % 4 == 0


def test_large_arrays_travel_raw_not_as_json() -> None:
    cloud = next(m for m in examples() if isinstance(m, PointCloud))
    enc = encode(cloud)
    assert len(enc.meta) < 400
    assert len(enc.payload) >= cloud.xyz.nbytes + cloud.t_offset_ns.nbytes


def _image() -> Image:
    return next(m for m in examples() if isinstance(m, Image))


def test_truncated_payload_is_rejected_with_reason() -> None:
    enc = encode(_image())
    with pytest.raises(SchemaError, match="payload truncated: array data needs bytes 0..9216") as err:
        decode(enc.schema_id, enc.meta, enc.payload[:-5], Image)
    assert err.value.reason == "truncated"


def test_oversized_payload_is_rejected() -> None:
    enc = encode(_image())
    with pytest.raises(SchemaError, match="payload has 9217 bytes, the arrays use 9216") as err:
        decode(enc.schema_id, enc.meta, enc.payload + b"\0", Image)
    assert err.value.reason == "oversized"


def test_wrong_version_names_both() -> None:
    enc = encode(_image())
    with pytest.raises(SchemaError, match=r"received umi3d.Image/7, this reader understands umi3d.Image/1"):
        decode("umi3d.Image/7", enc.meta, enc.payload, Image)


def test_wrong_schema_and_unknown_schema() -> None:
    enc = encode(_image())
    with pytest.raises(SchemaError, match=r"received schema umi3d.Image/1, expected umi3d.Imu/1"):
        decode(enc.schema_id, enc.meta, enc.payload, Imu)
    with pytest.raises(SchemaError, match=r"unknown schema acme.Thing/1") as err:
        decode("acme.Thing/1", b"{}", None)
    assert err.value.reason == "unknown_schema"
    with pytest.raises(SchemaError, match="malformed schema id"):
        decode("no-version", b"{}", None)


def test_schema_lookups_are_kept_only_when_they_succeed() -> None:
    """The registry keeps each reader's answers; a refusal must stay a refusal, every time."""
    for _ in range(2):
        assert lookup("umi3d.Image/1", Image) is Image
        assert lookup("umi3d.Image/1") is Image
        with pytest.raises(SchemaError, match="expected umi3d.Imu/1"):
            lookup("umi3d.Image/1", Imu)
        with pytest.raises(SchemaError, match="this reader understands umi3d.Image/1"):
            lookup("umi3d.Image/7", Image)
        with pytest.raises(SchemaError, match="unknown schema acme.Thing/1"):
            lookup("acme.Thing/1")


def test_malformed_headers() -> None:
    enc = encode(_image())
    with pytest.raises(SchemaError, match="header is not JSON"):
        decode(enc.schema_id, b"{not json", enc.payload, Image)
    with pytest.raises(SchemaError, match="width: Input should be greater than 0"):
        decode(enc.schema_id, enc.meta.replace(b'"width":64', b'"width":-1'), enc.payload, Image)
    with pytest.raises(SchemaError, match="lacks the __arrays__ table"):
        decode(enc.schema_id, b'{"header": {"stamp_ns": 1}}', enc.payload, Image)
    with pytest.raises(SchemaError, match=r"gyro.2: Field required"):
        decode("umi3d.Imu/1", b'{"header":{"stamp_ns":1},"gyro":[1,2],"acc":[1,2,3]}', None)
    with pytest.raises(SchemaError, match="bad shape"):
        decode(enc.schema_id, enc.meta.replace(b"[48,64,3]", b"[-48,64,3]"), enc.payload, Image)


def test_array_dtype_and_shape_are_enforced() -> None:
    with pytest.raises(ValueError, match="dtype"):
        Pose(
            header={"stamp_ns": 1},
            child_frame_id="x",
            position=(0, 0, 0),
            orientation_xyzw=(0, 0, 0, 1),
            covariance=np.eye(6, dtype=np.float32),
        )
    with pytest.raises(ValueError, match="shape"):
        Pose(
            header={"stamp_ns": 1},
            child_frame_id="x",
            position=(0, 0, 0),
            orientation_xyzw=(0, 0, 0, 1),
            covariance=np.eye(5),
        )


def test_unpack_rejects_garbage() -> None:
    with pytest.raises(SchemaError, match="shorter than its header"):
        unpack(b"U3")
    with pytest.raises(SchemaError, match="not a umi3d frame"):
        unpack(b"XXXX" + bytes(20))


def test_any_schema_reader_still_names_version_mismatch() -> None:
    enc = encode(_image())
    with pytest.raises(
        SchemaError, match=r"received umi3d.Image/2, this reader understands umi3d.Image/1"
    ) as e:
        decode("umi3d.Image/2", enc.meta, enc.payload)
    assert e.value.reason == "wrong_version"


def test_buffer_backed_arrays_are_sent_without_a_copy() -> None:
    frame = bytearray(48 * 64 * 3)
    img = _image().model_copy(update={"data": np.frombuffer(frame, np.uint8).reshape(48, 64, 3)})
    assert encode(img).payload is frame
    part = _image().model_copy(update={"data": np.frombuffer(frame, np.uint8)[:9].reshape(3, 3, 1)})
    assert encode(part).payload is not frame  # a view of part of a buffer is copied


def test_allocated_arrays_are_sent_without_a_copy() -> None:
    from umi3d.runtime.codec import allocate

    n = 500
    arrays = allocate(PointCloud, xyz=(n, 3), reflectivity=(n,), tag=(n,), line=(n,), t_offset_ns=(n,))
    arrays["xyz"][:] = np.arange(n * 3).reshape(n, 3)
    arrays["t_offset_ns"][:] = np.arange(n) * 7
    cloud = PointCloud(header={"stamp_ns": 5}, **arrays)
    enc = encode(cloud)
    assert enc.payload is arrays["xyz"].base.base.obj  # the allocated buffer itself
    back = decode(enc.schema_id, enc.meta, enc.payload, PointCloud)
    assert back.same_as(cloud)
    # A cloud whose arrays are separate is still encoded correctly (copied).
    copied = cloud.model_copy(update={"xyz": cloud.xyz.copy()})
    assert encode(copied).payload is not enc.payload
    assert decode(enc.schema_id, *(lambda e: (e.meta, e.payload))(encode(copied)), PointCloud).same_as(cloud)
