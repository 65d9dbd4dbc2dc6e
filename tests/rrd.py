"""Read a ``.rrd`` back with Rerun's own chunk reader, per entity, in logging order."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import pyarrow as pa
from rerun.chunk import RrdReader

ROW_ID = "rerun.controls.RowId"


@dataclass
class Entity:
    """Every row Rerun holds for one entity path of the recording."""

    static: bool = False
    sim_time_s: list[float] = field(default_factory=list)
    """The ``sim_time`` of each row, s (empty for static rows)."""
    columns: dict[str, list] = field(default_factory=dict)
    """Component column (``Archetype:component``) → one value per row."""

    def __len__(self) -> int:
        return len(next(iter(self.columns.values()), []))


def read_rrd(path: Path) -> dict[str, Entity]:
    """The recording store of ``path``: entity path (``/world/table``) → its rows.

    Rows are ordered by Rerun's row id, which increases in logging order.
    """
    rows: dict[str, list[tuple[bytes, float | None, dict[str, object]]]] = {}
    static: dict[str, bool] = {}
    for chunk in RrdReader(path).stream():
        batch = chunk.to_record_batch()
        names = [n for n in batch.schema.names if ":" in n]
        ids = batch.column(ROW_ID).to_pylist()
        times = (
            [t / 1e9 for t in batch.column("sim_time").cast(pa.int64()).to_pylist()]
            if "sim_time" in batch.schema.names
            else [None] * batch.num_rows
        )
        values = {n: batch.column(n).to_pylist() for n in names}
        static[chunk.entity_path] = chunk.is_static
        rows.setdefault(chunk.entity_path, []).extend(
            (ids[k], times[k], {n: values[n][k] for n in names}) for k in range(batch.num_rows)
        )
    out = {}
    for path_, entries in rows.items():
        entity = Entity(static=static[path_])
        names = sorted({n for _, _, cols in entries for n in cols})
        for _, t, cols in sorted(entries, key=lambda e: e[0]):
            if t is not None:
                entity.sim_time_s.append(t)
            for name in names:  # a chunk without a column has no value for it
                entity.columns.setdefault(name, []).append(cols.get(name))
        out[path_] = entity
    return out


@dataclass(frozen=True)
class View:
    """One view of the blueprint stored in an ``.rrd``."""

    name: str
    kind: str
    """Rerun's class identifier: ``3D``, ``TimeSeries``, ``TextLog``, …"""
    origin: str
    """The view's space origin, an entity path without its leading slash."""


def read_blueprint(path: Path) -> list[View]:
    """The views of the blueprint store Rerun saved in ``path`` next to the recording."""
    reader = RrdReader(path)
    (store,) = reader.blueprints()
    fields: dict[str, dict[str, object]] = {}
    for chunk in reader.stream(store=store):
        batch = chunk.to_record_batch()
        for name in batch.schema.names:
            if name.startswith("ViewBlueprint:"):
                value = batch.column(name).to_pylist()[-1]
                fields.setdefault(chunk.entity_path, {})[name] = value[0] if value else None
    return [
        View(
            name=str(f.get("ViewBlueprint:display_name")),
            kind=str(f["ViewBlueprint:class_identifier"]),
            origin=str(f["ViewBlueprint:space_origin"]),
        )
        for f in fields.values()
    ]
