"""The message base: a small typed header plus named numpy arrays that travel as raw bytes.

Every message class names its schema and version (`SCHEMA`, `VERSION`). Array fields are declared with
`Array(dtype, shape)`; they are excluded from the JSON part of a message and carried as one raw byte
buffer beside it (see `umi3d.runtime.codec`), so decoding yields numpy views without copies.
"""

from __future__ import annotations

import typing
from dataclasses import dataclass
from dataclasses import field as dataclass_field
from typing import Any, ClassVar

import numpy as np
from pydantic import BaseModel, ConfigDict, Field
from pydantic_core import core_schema


@dataclass(frozen=True)
class Array:
    """Annotation for an ndarray field: fixed dtype, shape with `None` for free dimensions.

    `shape=None` allows any number of dimensions (e.g. an image that is H×W or H×W×3, or JPEG bytes).
    """

    dtype: str
    shape: tuple[int | None, ...] | None = None
    # The parsed dtype, made once: every message built or decoded checks against it.
    np_dtype: np.dtype = dataclass_field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "np_dtype", np.dtype(self.dtype))

    def check(self, value: Any, field: str = "array") -> np.ndarray:
        arr = np.asarray(value, dtype=self.np_dtype) if not isinstance(value, np.ndarray) else value
        if arr.dtype != self.np_dtype:
            raise ValueError(f"{field}: dtype {arr.dtype.str} is not {self.np_dtype.str}")
        if self.shape is not None and (
            arr.ndim != len(self.shape)
            or any(want is not None and got != want for got, want in zip(arr.shape, self.shape))
        ):
            raise ValueError(f"{field}: shape {arr.shape} does not match {self.shape}")
        return arr

    def __get_pydantic_core_schema__(self, source: Any, handler: Any) -> core_schema.CoreSchema:
        return core_schema.no_info_plain_validator_function(
            self.check,
            serialization=core_schema.plain_serializer_function_ser_schema(
                lambda a: a.tolist(), when_used="json"
            ),
        )


def _find_array(annotation: Any) -> Array | None:
    """The Array spec inside `Annotated[np.ndarray, Array(...)] | None`, if any."""
    for meta in getattr(annotation, "__metadata__", ()):
        if isinstance(meta, Array):
            return meta
    for arg in typing.get_args(annotation):
        found = _find_array(arg)
        if found is not None:
            return found
    return None


class Header(BaseModel):
    """When, in which order and in which frame a message was measured."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    stamp_ns: int = Field(description="measurement time, int64 ns on the rig clock")
    seq: int = Field(0, ge=0, description="per-stream sequence number; gaps mean drops")
    frame_id: str = Field("", description="coordinate frame of the data (lidar, imu, camera, world, tcp)")
    source: str = Field("", description="node that produced the message")


class Message(BaseModel):
    """Base of every bus message. Subclasses set `SCHEMA` and `VERSION`."""

    model_config = ConfigDict(extra="forbid", arbitrary_types_allowed=True)

    SCHEMA: ClassVar[str] = ""
    VERSION: ClassVar[int] = 1
    # Filled by __pydantic_init_subclass__: the array fields in declaration order, with their specs.
    ARRAYS: ClassVar[dict[str, Array]] = {}

    header: Header

    @classmethod
    def __pydantic_init_subclass__(cls, **kwargs: Any) -> None:
        super().__pydantic_init_subclass__(**kwargs)
        cls.ARRAYS = {}
        for name, info in cls.model_fields.items():
            spec = next((m for m in info.metadata if isinstance(m, Array)), None) or _find_array(
                info.annotation
            )
            if spec is not None:
                cls.ARRAYS[name] = spec
        if cls.SCHEMA:
            from schemas.registry import register

            register(cls)

    @classmethod
    def schema_id(cls) -> str:
        """`name/version`, e.g. `umi3d.Imu/1`: what travels with every encoded message."""
        return f"{cls.SCHEMA}/{cls.VERSION}"

    @property
    def stamp_ns(self) -> int:
        return self.header.stamp_ns

    def arrays(self) -> dict[str, np.ndarray]:
        return {name: getattr(self, name) for name in self.ARRAYS}

    def same_as(self, other: Message) -> bool:
        """Exact equality, arrays compared bit for bit (dtype, shape and bytes)."""
        if type(self) is not type(other):
            return False
        names = set(self.ARRAYS)
        if self.model_dump(exclude=names) != other.model_dump(exclude=names):
            return False
        return all(_same_array(getattr(self, n), getattr(other, n)) for n in names)


def _same_array(a: np.ndarray | None, b: np.ndarray | None) -> bool:
    if a is None or b is None:
        return a is None and b is None
    return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()
