"""tandem's key expressions as legal ROS 2 names, and the keys rmw_zenoh would use for them.

A ROS 2 topic name (design article "Topic and Service name mapping to DDS") is ``/``-separated
tokens, each of ``[A-Za-z0-9_]`` not starting with a digit, with no ``__`` and no trailing
``_``. tandem's keys break that (``tandem/robot/1/state``, ``tandem/robot_agent.1/log``), so
:func:`topic` maps them, one way and without collisions over :mod:`common.keys`:

- a token that starts with a digit joins the token before it: ``robot/1`` → ``robot_1``;
- any other character (``.``, ``-``) becomes ``_``: ``robot_agent.1`` → ``robot_agent_1``;
- runs of ``_`` shrink to one, and a token's leading and trailing ``_`` go;
- the name is absolute: ``tandem/robot/1/state`` → ``/tandem/robot_1/state``.

:func:`rmw_zenoh_key` is the Zenoh key expression under which rmw_zenoh (the ROS 2 Zenoh
middleware, Jazzy and later) publishes a topic: ``<domain>/<topic without its leading
slash>/<DDS type name>/<RIHS01 type hash>``; a bridge that republishes tandem's messages as
CDR there is what a live ROS 2 graph on the same router sees (docs/ros2.md).
"""

from __future__ import annotations

import re

_TOKEN = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")


def legal(name: str) -> bool:
    """``name`` is a legal absolute ROS 2 topic name."""
    if not name.startswith("/") or name == "/" or name.endswith("/"):
        return False
    tokens = name[1:].split("/")
    return all(_TOKEN.match(t) and "__" not in t and not t.endswith("_") for t in tokens)


def _clean(token: str) -> str:
    token = re.sub(r"[^A-Za-z0-9_]", "_", token)
    return re.sub(r"_+", "_", token).strip("_")


def topic(key: str) -> str:
    """The ROS 2 topic for a tandem key (``tandem/robot/1/state`` → ``/tandem/robot_1/state``)."""
    tokens: list[str] = []
    for raw in key.strip("/").split("/"):
        token = _clean(raw)
        if not token:
            continue
        if token[0].isdigit():
            if tokens:
                tokens[-1] = f"{tokens[-1]}_{token}"
                continue
            token = f"n{token}"
        tokens.append(token)
    return "/" + "/".join(tokens)


def dds_type(typename: str) -> str:
    """``sensor_msgs/msg/Imu`` → ``sensor_msgs::msg::dds_::Imu_`` (the DDS type name)."""
    package, kind, name = typename.split("/")
    return f"{package}::{kind}::dds_::{name}_"


def rmw_zenoh_key(ros_topic: str, typename: str, type_hash: str, domain: int = 0) -> str:
    """The Zenoh key expression rmw_zenoh publishes ``ros_topic`` of ``typename`` on."""
    return f"{domain}/{ros_topic.strip('/')}/{dds_type(typename)}/{type_hash}"
