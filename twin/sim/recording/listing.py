"""What a ``.rrd`` holds, read back through rerun's own reader: entities, camera frames, views.

``python -m twin.sim.recording FILE.rrd`` prints it; the tests check recordings with it.
The reader is rerun-sdk's ``rerun.chunk.RrdReader`` (0.41): the recording store's chunks
give each entity's rows (temporal on ``sim_time``, or static), the blueprint store's give
the views (kind, name, origin, a fixed y range) in the layout's order, from the viewport's
root container down.
"""

from __future__ import annotations

import collections
import uuid
from dataclasses import dataclass, field
from pathlib import Path

__all__ = ["RecordingListing", "View", "read_listing", "format_listing"]


@dataclass
class View:
    kind: str                   # "3D", "2D", "TimeSeries", "TextDocument", ...
    name: str
    origin: str
    y_range: tuple[float, float] | None = None


@dataclass
class RecordingListing:
    path: Path
    temporal: dict[str, int] = field(default_factory=dict)     # entity -> rows on the timeline
    static: dict[str, int] = field(default_factory=dict)       # entity -> static rows
    timelines: set[str] = field(default_factory=set)
    views: list[View] = field(default_factory=list)
    texts: dict[str, str] = field(default_factory=dict)        # TextDocument entities

    def rows(self, entity: str) -> int:
        """Temporal rows of ``entity`` (with or without its leading '/')."""
        return self.temporal.get("/" + entity.lstrip("/"), 0)

    @property
    def entities(self) -> list[str]:
        return sorted(set(self.temporal) | set(self.static))


def read_listing(path: Path | str) -> RecordingListing:
    """Read a recording back (see the module doc)."""
    from rerun.chunk import RrdReader  # noqa: PLC0415 - rerun only when asked for

    path = Path(path)
    reader = RrdReader(str(path))
    out = RecordingListing(path)
    temporal, static = collections.Counter(), collections.Counter()
    for chunk in reader.stream().to_chunks():
        (static if chunk.is_static else temporal)[chunk.entity_path] += chunk.num_rows
        out.timelines.update(chunk.timeline_names)
        batch = chunk.to_record_batch()
        if "TextDocument:text" in batch.schema.names:
            out.texts[chunk.entity_path] = batch.column("TextDocument:text").to_pylist()[-1][0]
    out.temporal, out.static = dict(temporal), dict(static)
    blueprints = reader.blueprints()
    if blueprints:
        out.views = _views(reader, blueprints[0])
    return out


def _views(reader, store) -> list[View]:
    fields: dict[str, dict] = collections.defaultdict(dict)
    for chunk in reader.stream(store=store).to_chunks():
        batch = chunk.to_record_batch()
        for name in batch.schema.names:
            if ":" in name:
                values = batch.column(name).to_pylist()
                if values and values[-1] is not None:
                    fields[chunk.entity_path][name] = values[-1]
    views: dict[str, View] = {}
    for entity, f in fields.items():
        if "ViewBlueprint:class_identifier" in f:
            rng = fields.get(entity + "/ScalarAxis", {}).get("ScalarAxis:range")
            views[entity] = View(f["ViewBlueprint:class_identifier"][0], (f.get("ViewBlueprint:display_name") or [""])[0],
                                 (f.get("ViewBlueprint:space_origin") or [""])[0], tuple(rng[0]) if rng else None)
    ordered: list[View] = []

    def walk(entity: str) -> None:
        if entity in views:
            ordered.append(views.pop(entity))
        for child in (fields.get(entity, {}).get("ContainerBlueprint:contents") or []):
            walk("/" + child)

    root = fields.get("/viewport", {}).get("ViewportBlueprint:root_container")
    if root:
        walk(f"/container/{uuid.UUID(bytes=bytes(root[0]))}")
    return ordered + list(views.values())


def format_listing(listing: RecordingListing, camera_entity: str | None = None) -> str:
    """The listing as text: views in layout order, entities with their rows, camera frames."""
    from .style import CAMERA_ENTITY  # noqa: PLC0415
    camera = "/" + (camera_entity or CAMERA_ENTITY) + "/image"
    lines = [f"{listing.path}: {len(listing.entities)} entities, timelines {sorted(listing.timelines)}",
             f"camera frames ({camera}): {listing.temporal.get(camera, 0)}", "", "blueprint views (layout order):"]
    for v in listing.views:
        rng = f"  y {v.y_range[0]:g}..{v.y_range[1]:.4g}" if v.y_range else ""
        lines.append(f"  {v.kind:13s} {v.name!r:60s} origin /{v.origin.lstrip('/')}{rng}")
    lines += ["", "entities (temporal rows on sim_time / static rows):"]
    for e in listing.entities:
        lines.append(f"  {e:60s} {listing.temporal.get(e, 0):7d} {listing.static.get(e, 0):4d}")
    return "\n".join(lines)
