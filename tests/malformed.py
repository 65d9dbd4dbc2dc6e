"""Malformed payloads: bad JSON, wrong types, missing fields, NaN/inf, huge strings.

:func:`malformed_payloads` breaks one given JSON object; :func:`refused_payloads` builds, for
any message type, payloads of every class in :data:`PAYLOAD_CLASSES` that its receivers must
refuse (the fuzz suite, tests/test_fuzz.py, sends them to every key and queryable).
"""

from __future__ import annotations

import copy
import inspect
import json
import math
import random

from common import messages as m
from common.bus import decode
from common.keys import SERVICES, SIM_COMMANDS, Keys
from tests.samples import all_message_types, sample

WRONG_TYPES: list[object] = ["str", [1, 2], {"a": 1}, True, None]


def _without(doc: dict, field: str) -> dict:
    return {k: v for k, v in doc.items() if k != field}


def malformed_payloads(n: int, valid: dict, seed: int = 0) -> list[bytes]:
    """``n`` payloads, each broken in one way, derived from one ``valid`` JSON object."""
    rng = random.Random(seed)
    fields = list(valid)
    makers = [
        lambda: json.dumps(valid)[: rng.randint(0, len(json.dumps(valid)) - 1)].encode(),  # cut
        lambda: b"\xff\xfe" + bytes(rng.randrange(256) for _ in range(rng.randint(1, 40))),
        lambda: json.dumps({**valid, rng.choice(fields): rng.choice(WRONG_TYPES)}).encode(),
        lambda: json.dumps(_without(valid, rng.choice(fields))).encode(),
        lambda: json.dumps({**valid, rng.choice(fields): float("nan")}).encode(),
        lambda: json.dumps({**valid, rng.choice(fields): float("inf")}).encode(),
        lambda: json.dumps(
            {**valid, rng.choice(fields): "x" * rng.randint(3000, 200_000)}
        ).encode(),
        lambda: json.dumps({**valid, f"extra_{rng.randint(0, 9)}": 1}).encode(),
        lambda: json.dumps([valid]).encode(),
        lambda: b"",
        lambda: b"null",
        lambda: b"1e99999",
    ]
    return [makers[i % len(makers)]() for i in range(n)]


# -- payloads a receiver must refuse, generated from the message types ----------------------

PAYLOAD_CLASSES = (
    "random_bytes",
    "truncated",
    "wrong_type",
    "extra_field",
    "non_finite",
    "huge_number",
    "negative",
    "deep_nesting",
    "empty",
    "oversized",
    "other_type",
    "huge_string",
)
"""Every class :func:`refused_payloads` draws from, in turn."""

OVERSIZED_PER_KEY = 2
"""At most this many 5 MB payloads per key (the others' cycles go to the next class)."""

_TYPES = all_message_types()

_UNIVERSAL_WRONG: list[object] = [[{"a": 1}], {"wrong": [1]}]
"""Values no field of any message takes (every field is a scalar, a list, a map or a struct
with known fields)."""


def _leaves(doc: object, path: tuple = ()) -> list[tuple]:
    """Paths to every scalar leaf of a JSON document."""
    if isinstance(doc, dict):
        return [p for k, v in doc.items() for p in _leaves(v, (*path, k))]
    if isinstance(doc, list):
        return [p for i, v in enumerate(doc) for p in _leaves(v, (*path, i))]
    return [path]


def _get(doc: object, path: tuple) -> object:
    for part in path:
        doc = doc[part]  # type: ignore[index]
    return doc


def _set(doc: object, path: tuple, value: object) -> object:
    """A deep copy of ``doc`` with the leaf at ``path`` set to ``value``."""
    out = copy.deepcopy(doc)
    if not path:
        return value
    parent = _get(out, path[:-1])
    parent[path[-1]] = value  # type: ignore[index]
    return out


def _is_number(v: object) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


class _Maker:
    """Candidates of one payload class for one valid document."""

    def __init__(self, kind: type[m.Message], valid: dict, rng: random.Random) -> None:
        self.kind, self.valid, self.rng = kind, valid, rng
        self.leaves = _leaves(valid)
        self.numbers = [p for p in self.leaves if _is_number(_get(valid, p))]

    def _with(self, path: tuple, value: object) -> bytes:
        return json.dumps(_set(self.valid, path, value)).encode()

    def _some(self, paths: list[tuple], k: int = 8) -> list[tuple]:
        return self.rng.sample(paths, min(k, len(paths)))

    def random_bytes(self) -> list[bytes]:
        return [b"\xff" + bytes(self.rng.randrange(256) for _ in range(self.rng.randint(0, 60)))]

    def truncated(self) -> list[bytes]:
        text = json.dumps(self.valid).encode()
        return [text[: self.rng.randint(0, len(text) - 1)]]

    def wrong_type(self) -> list[bytes]:
        fields = self._some([(f,) for f in self.valid])
        return [self._with(p, self.rng.choice(_UNIVERSAL_WRONG)) for p in fields]

    def extra_field(self) -> list[bytes]:
        return [json.dumps({**self.valid, f"extra_{self.rng.randint(0, 99)}": 1}).encode()]

    def non_finite(self) -> list[bytes]:
        value = self.rng.choice([math.nan, math.inf, -math.inf])
        return [self._with(p, value) for p in self._some(self.numbers or self.leaves)]

    def huge_number(self) -> list[bytes]:
        value = self.rng.choice([1e308, -1e308])
        return [self._with(p, value) for p in self._some(self.numbers or self.leaves)]

    def negative(self) -> list[bytes]:
        masses = [p for p in self.numbers if "mass" in str(p[-1])]
        paths = self._some(masses) + self._some(self.numbers or self.leaves)
        return [self._with(p, -1.0) for p in paths] + [self._with(p, -1e308) for p in paths]

    def deep_nesting(self) -> list[bytes]:
        deep = "[" * 1000 + "]" * 1000
        fields = self._some([(f,) for f in self.valid])
        out = [json.dumps(_set(self.valid, p, "@@")).replace('"@@"', deep) for p in fields]
        return [s.encode() for s in out] + [deep.encode()]

    def empty(self) -> list[bytes]:
        return [self.rng.choice([b" ", b"null", b"{}", b"[]"]), b""]

    def oversized(self) -> list[bytes]:
        return [json.dumps({"x": "x" * 5_000_000}).encode()]

    def other_type(self) -> list[bytes]:
        others = [t for t in _TYPES if t is not self.kind]
        return [m.encode(sample(t, self.rng.randint(0, 99))) for t in self.rng.sample(others, 6)]

    def huge_string(self) -> list[bytes]:
        text = "x" * self.rng.randint(3000, 200_000)
        return [self._with(p, text) for p in self._some(self.leaves)]


def refused(payload: bytes, kind: type[m.Message]) -> bool:
    """Whether the bus's decode path refuses ``payload`` as ``kind``."""
    try:
        decode(payload, kind)
    except m.DecodeError:
        return True
    return False


def refused_payloads(kind: type[m.Message], n: int, seed: int = 0) -> list[tuple[str, bytes]]:
    """``n`` payloads ``(class, bytes)`` that ``kind``'s receivers must refuse, cycling through
    :data:`PAYLOAD_CLASSES` (at most :data:`OVERSIZED_PER_KEY` of 5 MB), each built from a
    valid sample of ``kind`` (:func:`tests.samples.sample`), so a new message type or field is
    covered without a test written for it. Raises if a class cannot break ``kind`` (a field
    without a limit)."""
    rng = random.Random(seed)
    valid = json.loads(m.encode(sample(kind, seed)))
    maker = _Maker(kind, valid, rng)
    out: list[tuple[str, bytes]] = []
    oversized = 0
    classes = list(PAYLOAD_CLASSES)
    i = 0
    while len(out) < n:
        name = classes[i % len(classes)]
        i += 1
        if name == "oversized":
            if oversized >= OVERSIZED_PER_KEY:
                continue
            oversized += 1
        candidates = getattr(maker, name)()
        payload = next((p for p in candidates if refused(p, kind)), None)
        if payload is None:
            raise AssertionError(f"{name}: no payload of this class is refused as {kind.__name__}")
        out.append((name, payload))
    return out


_DOMAINS: dict[str, tuple] = {"robot": (1, 2), "service": SERVICES, "name": SIM_COMMANDS}
"""The values each parameter of a :class:`~common.keys.Keys` method takes."""


def every_key(keys: Keys) -> list[str]:
    """Every concrete key :class:`~common.keys.Keys` defines (wildcards left out), read off the
    class itself, so a key added there is in the list. Raises for a method whose parameter
    has no domain in :data:`_DOMAINS`."""
    out: list[str] = []
    for name, attr in vars(Keys).items():
        if name.startswith("_") or name in ("message_type", "request_type", "root"):
            continue
        if isinstance(attr, property):
            out.append(getattr(keys, name))
        elif inspect.isfunction(attr):
            (param,) = list(inspect.signature(attr).parameters)[1:]
            if param not in _DOMAINS:
                raise AssertionError(f"Keys.{name}({param}): no domain for {param!r}")
            out += [getattr(keys, name)(v) for v in _DOMAINS[param]]
    return sorted(k for k in set(out) if "*" not in k)
