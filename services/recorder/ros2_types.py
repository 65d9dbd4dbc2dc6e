"""ROS 2 standard messages by type name, from rosbags' type store (no ROS install needed).

:class:`Ros2Types` builds a message of any ROS 2 Jazzy standard type with the fields given and
every other field at its zero value, gives its ``ros2msg`` schema (the type's definition and
those of every type it uses, concatenated as rosbag2 writes them) and encodes it as CDR
(little endian, with its encapsulation header).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from rosbags.interfaces import Nodetype
from rosbags.typesys import Stores, get_typestore

STORE = Stores.ROS2_JAZZY
_NUMPY = {
    "bool": np.bool_,
    "int8": np.int8,
    "uint8": np.uint8,
    "int16": np.int16,
    "uint16": np.uint16,
    "int32": np.int32,
    "uint32": np.uint32,
    "int64": np.int64,
    "uint64": np.uint64,
    "float32": np.float32,
    "float64": np.float64,
}


_DEFAULTS = {"geometry_msgs/msg/Quaternion": {"w": 1.0}}
"""Defaults of the ``.msg`` files that are not zero (the identity rotation)."""


class Ros2Types:
    """Builds ROS 2 messages by type name, every field not given at its zero value."""

    def __init__(self) -> None:
        self.store = get_typestore(STORE)
        self._defaults: dict[str, tuple[type, dict[str, Any]]] = {}
        """Per type: its class and each field's zero value (shared: never mutated)."""

    def make(self, typename: str, **fields: Any) -> Any:
        entry = self._defaults.get(typename)
        if entry is None:
            msgdef = self.store.get_msgdef(typename)
            zeros = {name: self._zero(node, spec) for name, (node, spec) in msgdef.fields}
            zeros.update(_DEFAULTS.get(typename, {}))
            entry = self._defaults[typename] = (msgdef.cls, zeros)
        cls, zeros = entry
        return cls(**{**zeros, **fields})

    def _zero(self, node: Nodetype, spec: Any) -> Any:
        if node == Nodetype.BASE:
            base = spec[0]
            return "" if base == "string" else False if base == "bool" else _NUMPY[base](0).item()
        if node == Nodetype.NAME:
            return self.make(spec)
        (inner, inner_spec), size = spec
        if inner == Nodetype.BASE and inner_spec[0] in _NUMPY:
            return np.zeros(size if node == Nodetype.ARRAY else 0, dtype=_NUMPY[inner_spec[0]])
        if node == Nodetype.ARRAY:
            return [self._zero(inner, inner_spec) for _ in range(size)]
        return []

    def schema(self, typename: str) -> bytes:
        """The ``ros2msg`` schema: the type's definition and every type it uses."""
        text, _ = self.store.generate_msgdef(typename, ros_version=2)
        return text.encode()

    def encode(self, msg: Any, typename: str) -> bytes:
        return bytes(self.store.serialize_cdr(msg, typename))
