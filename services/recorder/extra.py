"""Extra channels: typed views (Foxglove protobuf, ROS 2 CDR) derived from tandem's messages.

The JSON channels are the record; an extra channel is derived from them as they are written
(:class:`services.recorder.mcap_run.RunWriter`), on the same ``log_time`` (run time) and
``publish_time`` (wall clock). An :class:`ExtraChannels` reads decoded messages of the
types it lists and returns encoded messages for its own topics. A failure to derive one
(a bug, a value a schema cannot hold) is counted per set (``extra_errors:<name>`` in the
file's ``loss`` metadata) and never stops the recording.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import Protocol

from common import messages as m


@dataclass(frozen=True)
class Derived:
    """One encoded message of an extra channel."""

    topic: str
    schema: str
    """The schema's name (``foxglove.SceneUpdate``, ``sensor_msgs/msg/Imu``)."""
    data: bytes
    log_time_ns: int | None = None
    """Its own run time, ns (None: the source message's)."""


class ExtraChannels(Protocol):
    """A set of derived channels in one encoding."""

    name: str
    """``foxglove`` or ``ros2``."""
    schema_encoding: str
    """MCAP schema encoding (``protobuf``, ``ros2msg``)."""
    message_encoding: str
    """MCAP message encoding (``protobuf``, ``cdr``)."""
    kinds: frozenset[type[m.Message]]
    """The message types it reads."""

    def schema(self, name: str) -> bytes:
        """The schema data for ``name`` (a FileDescriptorSet, a ros2msg text)."""
        ...

    def on_file(self) -> None:
        """A new file was opened: what is static (the map) is due again."""
        ...

    def derive(self, key: str, msg: m.Message, log_time_ns: int) -> Iterable[Derived]:
        """The messages ``msg`` (received on ``key``) makes, at run time ``log_time_ns``."""
        ...
