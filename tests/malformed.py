"""Malformed payloads: bad JSON, wrong types, missing fields, NaN/inf, huge strings."""

from __future__ import annotations

import json
import random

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
