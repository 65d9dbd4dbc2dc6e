"""Valid sample messages built from the message types themselves (msgspec type info).

Every field gets a value that satisfies its declared constraints, so a new message type is
covered by the round-trip and schema tests without writing a sample by hand.
"""

from __future__ import annotations

import inspect
import random

import msgspec
import msgspec.inspect as mi

from common import messages as m


def all_message_types() -> list[type[m.Message]]:
    return [
        obj
        for _, obj in inspect.getmembers(m, inspect.isclass)
        if issubclass(obj, m.Message) and obj is not m.Message
    ]


def _value(t: mi.Type, rng: random.Random) -> object:
    if isinstance(t, mi.Metadata):
        return _value(t.type, rng)
    if isinstance(t, mi.FloatType):
        lo = t.ge if t.ge is not None else (t.gt + 1e-3 if t.gt is not None else -10.0)
        hi = t.le if t.le is not None else (t.lt - 1e-3 if t.lt is not None else 10.0)
        return rng.uniform(lo, hi)
    if isinstance(t, mi.IntType):
        lo = t.ge if t.ge is not None else 0
        hi = t.le if t.le is not None else lo + 100
        return rng.randint(lo, hi)
    if isinstance(t, mi.BoolType):
        return rng.random() < 0.5
    if isinstance(t, mi.StrType):
        return "sample_" + str(rng.randint(0, 99))
    if isinstance(t, mi.LiteralType):
        return t.values[0]
    if isinstance(t, mi.ListType):
        n = t.min_length if t.min_length is not None else 2
        return [_value(t.item_type, rng) for _ in range(n)]
    if isinstance(t, mi.DictType):
        return {f"k{i}": _value(t.value_type, rng) for i in range(2)}
    if isinstance(t, mi.UnionType):
        non_none = [x for x in t.types if not isinstance(x, mi.NoneType)]
        return _value(non_none[0], rng)
    if isinstance(t, mi.StructType):
        return _struct(t, rng)
    if isinstance(t, mi.AnyType):
        return 1.5
    raise TypeError(f"no sample for {t!r}")


def _struct(t: mi.StructType, rng: random.Random) -> dict:
    return {f.encode_name: _value(f.type, rng) for f in t.fields}


def sample(kind: type[m.Message], seed: int = 0) -> m.Message:
    """A valid instance of ``kind`` with every field (optional ones too) filled."""
    info = mi.type_info(kind)
    assert isinstance(info, mi.StructType)
    return msgspec.convert(_struct(info, random.Random(seed)), kind)
