"""Motion primitives of the object-centre lattice (x, y, θ), section 3.1, as *data*.

A primitive moves the object's centre from a lattice state (cell centre, heading index h)
to another; its end is an integer cell offset and a heading index, so successors stay on
the lattice. The set fits a humanoid pair carrying a table (robot 1 walking forward, robot 2
backward, common.pair): forward and backward (long and short), sidestep left and right,
turn in place by one heading, and forward / backward arcs that turn by one heading.

The table is written by :func:`generate_primitives` to ``services/planner/primitives.json``
(``python -m services.planner.primitives``) and read back by :func:`load_primitives`. Each
primitive carries its swept poses (relative to its start cell centre), sampled densely
enough that no point of a footprint of radius ``max_radius`` moves more than half a cell
between samples. Costs are not stored: they are durations computed from the scenario's
speeds (:func:`primitive_duration`), so the table does not depend on gait tuning.
"""

from __future__ import annotations

import argparse
import json
import math
from dataclasses import dataclass
from pathlib import Path

from common.geometry import wrap_angle

PRIMITIVES_DIR = Path(__file__).resolve().parent
DEFAULT_PATH = PRIMITIVES_DIR / "primitives.json"

KINDS = ("forward", "backward", "sidestep", "turn", "arc_forward", "arc_backward")


@dataclass(frozen=True)
class Primitive:
    """One motion of the object centre from heading index ``start_heading``.

    ``dx, dy`` are the end offset in cells, ``dh`` the heading-index change (±1 or 0),
    ``samples`` the swept poses (x, y in m relative to the start cell centre, θ in rad,
    absolute), first = start pose, last = end pose.
    """

    start_heading: int
    kind: str
    dx: int
    dy: int
    dh: int
    samples: tuple[tuple[float, float, float], ...]

    @property
    def end_heading_delta(self) -> float:
        """Signed heading change, rad."""
        return self.samples[-1][2] - self.samples[0][2]


@dataclass(frozen=True)
class PrimitiveSet:
    resolution: float
    """Cell size the offsets are expressed in, m."""
    headings: int
    max_radius: float
    """Footprint radius the sampling density was chosen for, m."""
    primitives: tuple[Primitive, ...]

    def from_heading(self, h: int) -> list[Primitive]:
        return [p for p in self.primitives if p.start_heading == h]


def heading_angle(h: int, headings: int) -> float:
    """Angle of heading index h, rad, in [0, 2π)."""
    return (h % headings) * 2.0 * math.pi / headings


def _snap_vector(direction: float, length_cells: float) -> tuple[int, int]:
    """Integer cell vector closest in angle to ``direction`` with a length near the target.

    Searched over vectors whose norm is within [0.75, 1.5] of the target; ties by length.
    """
    best: tuple[float, float, int, int] | None = None
    r = math.ceil(length_cells * 1.5) + 1
    for a in range(-r, r + 1):
        for b in range(-r, r + 1):
            n = math.hypot(a, b)
            if n < max(0.75 * length_cells, 1.0) or n > 1.5 * length_cells + 1e-9:
                continue
            err = abs(wrap_angle(math.atan2(b, a) - direction))
            key = (round(err, 6), abs(n - length_cells), a, b)
            if best is None or key < best:
                best = key
    assert best is not None
    return best[2], best[3]


def _sample(
    start_theta: float,
    end: tuple[float, float, float],
    resolution: float,
    max_radius: float,
) -> tuple[tuple[float, float, float], ...]:
    """Linear interpolation of position and heading, every ≤ half a cell of footprint motion."""
    ex, ey, eth = end
    sweep = math.hypot(ex, ey) + max_radius * abs(eth - start_theta)
    n = max(1, math.ceil(sweep / (0.5 * resolution)))
    return tuple(
        (ex * k / n, ey * k / n, start_theta + (eth - start_theta) * k / n) for k in range(n + 1)
    )


def generate_primitives(
    resolution: float = 0.025,
    headings: int = 16,
    long_step: float = 0.2,
    short_step: float = 0.05,
    sidestep: float = 0.05,
    max_radius: float = 0.6,
) -> PrimitiveSet:
    """Build the primitive table for a lattice (cell size m, heading count).

    Lengths are in m and are snapped to the integer cell vector closest in direction.
    """
    dtheta = 2.0 * math.pi / headings
    prims: list[Primitive] = []
    for h in range(headings):
        th = heading_angle(h, headings)

        def add(
            kind: str, direction: float, length: float, dh: int, th: float = th, h: int = h
        ) -> None:
            if length > 0.0:
                a, b = _snap_vector(direction, length / resolution)
            else:
                a, b = 0, 0
            end = (a * resolution, b * resolution, th + dh * dtheta)
            prims.append(Primitive(h, kind, a, b, dh, _sample(th, end, resolution, max_radius)))

        for length in (long_step, short_step):
            add("forward", th, length, 0)
            add("backward", th + math.pi, length, 0)
        add("sidestep", th + 0.5 * math.pi, sidestep, 0)
        add("sidestep", th - 0.5 * math.pi, sidestep, 0)
        for dh in (1, -1):
            add("turn", 0.0, 0.0, dh)
            # An arc's chord points along the mean heading.
            add("arc_forward", th + 0.5 * dh * dtheta, long_step, dh)
            add("arc_backward", th + math.pi + 0.5 * dh * dtheta, long_step, dh)
    return PrimitiveSet(resolution, headings, max_radius, tuple(prims))


def primitive_duration(
    prim: Primitive,
    walking_speed: float,
    sidestep_speed: float,
    turn_rate: float,
    resolution: float,
) -> float:
    """Duration of a primitive at the pair's speeds, s: its lattice cost.

    The displacement is split in the frame of the mean heading into ``along`` (walked at
    ``walking_speed``, m/s) and ``lateral`` (sidestepped at ``sidestep_speed``); translation
    time is ``hypot(along/v, lateral/v_side)`` (≥ distance / max speed, which keeps the
    heuristic admissible), rotation time ``|Δθ| / turn_rate``; both happen together, so the
    duration is their maximum.
    """
    dx, dy = prim.dx * resolution, prim.dy * resolution
    mean = 0.5 * (prim.samples[0][2] + prim.samples[-1][2])
    c, s = math.cos(mean), math.sin(mean)
    along, lateral = c * dx + s * dy, -s * dx + c * dy
    trans = math.hypot(along / walking_speed, lateral / sidestep_speed)
    return max(trans, abs(prim.end_heading_delta) / turn_rate)


def to_json(ps: PrimitiveSet) -> dict:
    return {
        "resolution": ps.resolution,
        "headings": ps.headings,
        "max_radius": ps.max_radius,
        "primitives": [
            {
                "start_heading": p.start_heading,
                "kind": p.kind,
                "dx": p.dx,
                "dy": p.dy,
                "dh": p.dh,
                "samples": [[round(v, 9) for v in s] for s in p.samples],
            }
            for p in ps.primitives
        ],
    }


def from_json(data: dict) -> PrimitiveSet:
    prims = tuple(
        Primitive(
            int(p["start_heading"]),
            str(p["kind"]),
            int(p["dx"]),
            int(p["dy"]),
            int(p["dh"]),
            tuple((float(a), float(b), float(c)) for a, b, c in p["samples"]),
        )
        for p in data["primitives"]
    )
    for p in prims:
        if p.kind not in KINDS:
            raise ValueError(f"unknown primitive kind {p.kind!r}")
    return PrimitiveSet(
        float(data["resolution"]), int(data["headings"]), float(data["max_radius"]), prims
    )


def load_primitives(path: str | Path = DEFAULT_PATH) -> PrimitiveSet:
    """Read a primitive table (JSON written by :func:`write_primitives`)."""
    return from_json(json.loads(Path(path).read_text()))


def write_primitives(ps: PrimitiveSet, path: str | Path = DEFAULT_PATH) -> None:
    Path(path).write_text(json.dumps(to_json(ps), separators=(",", ":")) + "\n")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="Generate the lattice motion primitive table.")
    ap.add_argument("--resolution", type=float, default=0.025)
    ap.add_argument("--headings", type=int, default=16)
    ap.add_argument("--out", type=Path, default=DEFAULT_PATH)
    args = ap.parse_args(argv)
    ps = generate_primitives(args.resolution, args.headings)
    write_primitives(ps, args.out)
    print(
        f"{len(ps.primitives)} primitives, {ps.headings} headings, {ps.resolution} m -> {args.out}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
