"""Message codec: a JSON header plus one raw buffer holding every array, aligned.

    encode(msg)  -> Encoded(schema_id, meta, payload)
    decode(schema_id, meta, payload, expected=Imu) -> Imu

Messages without arrays are just their pydantic JSON (`payload` is None). Messages with arrays carry
the JSON of the scalar fields plus `"__arrays__": {name: shape}` in `meta`, and the arrays back to back
in `payload`, each starting at a multiple of 8 bytes. Decoding makes numpy views into `payload`:
no copies. On the bus, `meta` rides in the zenoh attachment and the schema id in the encoding; in files
(`pack`/`unpack`) all three share one buffer.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass

import numpy as np
from pydantic import ValidationError
from pydantic_core import from_json

from schemas.base import Message
from schemas.registry import SchemaError, lookup

ALIGN = 8
ARRAYS_KEY = "__arrays__"
_FRAME_MAGIC = b"U3D1"
_FRAME_HEAD = struct.Struct("<4sHI")  # magic, schema-id length, meta length


@dataclass(frozen=True)
class Encoded:
    schema_id: str
    meta: bytes
    payload: bytes | bytearray | None  # None: the message has no array fields

    @property
    def nbytes(self) -> int:
        return len(self.meta) + (len(self.payload) if self.payload is not None else 0)


def _padded(n: int) -> int:
    return (n + ALIGN - 1) // ALIGN * ALIGN


def encode(msg: Message) -> Encoded:
    cls = type(msg)
    if not cls.ARRAYS:
        return Encoded(cls.schema_id(), msg.model_dump_json().encode(), None)
    present = [(name, arr) for name, arr in msg.arrays().items() if arr is not None]
    scalar_json = msg.__pydantic_serializer__.to_json(msg, exclude=_array_names(cls))
    return Encoded(cls.schema_id(), scalar_json[:-1] + _shapes_json(present), _join(present))


_ARRAY_NAMES: dict[type[Message], set[str]] = {}  # per class: the fields the JSON part leaves out


def _array_names(cls: type[Message]) -> set[str]:
    names = _ARRAY_NAMES.get(cls)
    if names is None:
        names = _ARRAY_NAMES[cls] = set(cls.ARRAYS)
    return names


def _shapes_json(present: list[tuple[str, np.ndarray]]) -> bytes:
    """`,"__arrays__":{name:[dims]...}}`: the bytes json.dumps would give (names are identifiers, dims
    ints), without its Python-level encoder (at a sensor's rate every step runs with cold caches, and
    json.dumps is ~0.1 ms of them)."""
    tables = ",".join(f'"{name}":[{",".join(map(str, arr.shape))}]' for name, arr in present)
    return f',"{ARRAYS_KEY}":{{{tables}}}}}'.encode()


def _layout(arrays: list[tuple[str, np.dtype, tuple[int, ...]]]) -> tuple[list[int], int]:
    """Start offset of each array (each aligned to ALIGN) and the total payload length."""
    starts, offset = [], 0
    for _, dtype, shape in arrays:
        offset = _padded(offset)
        starts.append(offset)
        offset += math.prod(shape) * dtype.itemsize
    return starts, offset


class _Packed(bytearray):
    """The buffer behind `allocate`'s arrays; remembers which array objects view it, and where."""

    __slots__ = ("views",)
    views: list[tuple[str, int]]


def allocate(cls: type[Message], **shapes: tuple[int, ...]) -> dict[str, np.ndarray]:
    """Arrays for a `cls` message, laid out in one buffer exactly as the codec sends them.

    A producer that fills these in place (e.g. a LiDAR scan assembler) is published without a copy.
    """
    names = [n for n in cls.ARRAYS if n in shapes]
    spec = [(n, cls.ARRAYS[n].np_dtype, tuple(shapes[n])) for n in names]
    starts, total = _layout(spec)
    buf = _Packed(total)
    arrays = {
        name: np.frombuffer(buf, dtype, math.prod(shape), start).reshape(shape)
        for (name, dtype, shape), start in zip(spec, starts)
    }
    buf.views = [(name, id(arr)) for name, arr in arrays.items()]
    return arrays


def _join(present: list[tuple[str, np.ndarray]]) -> bytes | bytearray:
    shared = _shared_buffer(present)
    if shared is not None:
        return shared
    if len(present) == 1:
        ((_, arr),) = present
        # Zero-copy when the array already views a whole bytes/bytearray buffer (a JPEG from the encoder,
        # a frame grabbed into a buffer): zenoh takes either as it is.
        whole = _whole_buffer(arr)
        return whole if whole is not None else arr.tobytes()
    starts, total = _layout([(name, arr.dtype, arr.shape) for name, arr in present])
    out = bytearray(total)
    for start, (_, arr) in zip(starts, present):
        out[start : start + arr.nbytes] = np.ascontiguousarray(arr).reshape(-1).view(np.uint8).data
    return bytes(out)


def _buffer_of(arr: np.ndarray) -> bytes | bytearray | None:
    base = arr.base
    while isinstance(base, np.ndarray):
        base = base.base
    if isinstance(base, memoryview):  # np.frombuffer(bytearray) keeps a memoryview of it
        base = base.obj
    return base if isinstance(base, bytes | bytearray) and len(base) else None


def _whole_buffer(arr: np.ndarray) -> bytes | bytearray | None:
    """The bytes/bytearray that `arr` views exactly (same start, same size), if any.

    A contiguous array inside a buffer that is as long as the buffer starts where the buffer starts,
    so the sizes alone decide (no data-pointer lookups: those cost ~0.1 ms cold at a sensor's rate).
    """
    base = _buffer_of(arr)
    if base is None or arr.nbytes != len(base) or not arr.flags.c_contiguous:
        return None
    return base


def _shared_buffer(present: list[tuple[str, np.ndarray]]) -> bytes | bytearray | None:
    """The `allocate` buffer behind these exact arrays (same objects, same order), if any."""
    if not present:
        return None
    base = present[0][1].base
    while isinstance(base, np.ndarray):
        base = base.base
    packed = base.obj if isinstance(base, memoryview) else None
    if not isinstance(packed, _Packed):
        return None
    return packed if packed.views == [(name, id(arr)) for name, arr in present] else None


def decode(
    schema_id: str, meta: bytes, payload: bytes | None, expected: type[Message] | None = None
) -> Message:
    """Rebuild a message. Raises SchemaError (with `.reason`) for anything that is not a valid one."""
    cls = lookup(schema_id, expected)
    try:
        if not cls.ARRAYS:
            return cls.model_validate_json(meta)
        fields = from_json(meta)
    except ValidationError as e:
        raise SchemaError("malformed", f"{schema_id}: invalid message: {_first_error(e)}") from None
    except (ValueError, UnicodeDecodeError) as e:
        raise SchemaError("malformed", f"{schema_id}: header is not JSON ({e})") from None
    if not isinstance(fields, dict) or not isinstance(fields.get(ARRAYS_KEY), dict):
        raise SchemaError("malformed", f"{schema_id}: header lacks the {ARRAYS_KEY} table")
    shapes = fields.pop(ARRAYS_KEY)
    fields.update(_split(schema_id, cls, shapes, payload or b""))
    try:
        return cls.model_validate(fields)
    except ValidationError as e:
        raise SchemaError("malformed", f"{schema_id}: invalid message: {_first_error(e)}") from None


def _split(schema_id: str, cls: type[Message], shapes: dict, payload: bytes) -> dict[str, np.ndarray]:
    arrays: dict[str, np.ndarray] = {}
    unknown = set(shapes) - set(cls.ARRAYS)
    if unknown:
        raise SchemaError("malformed", f"{schema_id}: unknown array fields {sorted(unknown)}")
    offset = 0
    for name in (n for n in cls.ARRAYS if n in shapes):
        shape = shapes[name]
        if not isinstance(shape, list) or not all(isinstance(d, int) and d >= 0 for d in shape):
            raise SchemaError("malformed", f"{schema_id}: bad shape {shape!r} for array {name}")
        dtype = cls.ARRAYS[name].np_dtype
        count = math.prod(shape)
        nbytes = count * dtype.itemsize
        offset = _padded(offset)
        if offset + nbytes > len(payload):
            raise SchemaError(
                "truncated",
                f"{schema_id}: payload truncated: array {name} needs bytes {offset}..{offset + nbytes}, "
                f"payload has {len(payload)}",
            )
        arrays[name] = np.frombuffer(payload, dtype, count, offset).reshape(shape)
        offset += nbytes
    if offset != len(payload):
        raise SchemaError(
            "oversized", f"{schema_id}: payload has {len(payload)} bytes, the arrays use {offset}"
        )
    return arrays


def _first_error(e: ValidationError) -> str:
    err = e.errors()[0]
    where = ".".join(str(p) for p in err["loc"]) or "message"
    return f"{where}: {err['msg']}"


# -- single-buffer framing for files and sockets ---------------------------------------------------------


def pack(msg: Message) -> bytes:
    """One self-describing buffer: magic, schema id, meta, payload."""
    enc = encode(msg)
    sid = enc.schema_id.encode()
    return b"".join(
        [_FRAME_HEAD.pack(_FRAME_MAGIC, len(sid), len(enc.meta)), sid, enc.meta, enc.payload or b""]
    )


def unpack(buf: bytes, expected: type[Message] | None = None) -> Message:
    if len(buf) < _FRAME_HEAD.size:
        raise SchemaError("truncated", f"frame of {len(buf)} bytes is shorter than its header")
    magic, sid_len, meta_len = _FRAME_HEAD.unpack_from(buf)
    if magic != _FRAME_MAGIC:
        raise SchemaError("malformed", f"not a umi3d frame (magic {magic!r})")
    start = _FRAME_HEAD.size
    if start + sid_len + meta_len > len(buf):
        raise SchemaError("truncated", "frame truncated inside its header")
    schema_id = buf[start : start + sid_len].decode("ascii", "replace")
    meta = buf[start + sid_len : start + sid_len + meta_len]
    rest = buf[start + sid_len + meta_len :]
    return decode(schema_id, meta, rest if lookup(schema_id, expected).ARRAYS else None, expected)
