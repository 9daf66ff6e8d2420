"""Schema registry: `name/version` → message class, and the errors a reader raises."""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from schemas.base import Message

_REGISTRY: dict[str, type[Message]] = {}
# Every message's header is looked up: the answers are kept (only the successful ones, so the table
# holds at most one entry per registered schema and reader, whatever a sender puts in its headers).
_FOUND: dict[tuple[str, type[Message] | None], type[Message]] = {}


class SchemaError(ValueError):
    """A payload whose schema is unknown, incompatible or malformed. Services count and drop these."""

    def __init__(self, reason: str, message: str):
        super().__init__(message)
        self.reason = reason  # short machine-readable kind: unknown_schema, wrong_version, malformed, ...


def register(cls: type[Message]) -> None:
    known = _REGISTRY.get(cls.schema_id())
    if known is not None and known is not cls and known.__qualname__ != cls.__qualname__:
        raise RuntimeError(f"schema {cls.schema_id()} registered twice ({known} and {cls})")
    _REGISTRY[cls.schema_id()] = cls
    _FOUND.clear()  # a class registered again (a reloaded module): its old self must not be answered


def split_schema_id(schema_id: str) -> tuple[str, int]:
    name, sep, version = schema_id.rpartition("/")
    if not sep or not name or not version.isdigit():
        raise SchemaError("malformed", f"malformed schema id {schema_id!r} (expected 'name/version')")
    return name, int(version)


def lookup(schema_id: str, expected: type[Message] | None = None) -> type[Message]:
    """The class for `schema_id`, checked against `expected` when given.

    Raises SchemaError naming both the schema received and the one expected.
    """
    cls = _FOUND.get((schema_id, expected))
    if cls is None:
        cls = _FOUND[(schema_id, expected)] = _lookup(schema_id, expected)
    return cls


def _lookup(schema_id: str, expected: type[Message] | None) -> type[Message]:
    name, version = split_schema_id(schema_id)
    if expected is not None:
        if name != expected.SCHEMA:
            raise SchemaError("wrong_schema", f"received schema {schema_id}, expected {expected.schema_id()}")
        if version != expected.VERSION:
            raise SchemaError(
                "wrong_version",
                f"incompatible schema version: received {schema_id}, this reader understands "
                f"{expected.schema_id()}",
            )
        return expected
    cls = _REGISTRY.get(schema_id)
    if cls is None:
        versions = sorted(k for k in _REGISTRY if k.startswith(name + "/"))
        if versions:
            raise SchemaError(
                "wrong_version",
                f"incompatible schema version: received {schema_id}, this reader understands "
                f"{', '.join(versions)}",
            )
        raise SchemaError("unknown_schema", f"unknown schema {schema_id}")
    return cls


def all_schemas() -> dict[str, type[Message]]:
    return dict(_REGISTRY)
