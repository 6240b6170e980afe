"""Read a recording back: for tests, and for users who want numbers out of a log.

`read_mcap` decodes every message of an MCAP file (protobuf through mcap-protobuf-support's
decoder, JSON through `json`); `mcap_log_times` reads an MCAP front to back, also one that a hard
kill cut short; `read_rrd` summarizes an .rrd with Rerun's own loader (`rerun.chunk.RrdReader`),
with or without its footer, and `read_rrd_entity` returns one entity's component values. All import
their libraries only when called.
"""

from __future__ import annotations

import json
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

__all__ = ["McapContents", "RrdContents", "read_mcap", "mcap_log_times", "read_rrd", "read_rrd_entity"]


@dataclass(frozen=True)
class McapContents:
    """Everything in an MCAP file, decoded.

    Attributes:
        topics: Topic -> list of (log_time [ns], decoded message), in log-time order. Protobuf
            messages are message objects, JSON messages are dicts.
        schemas: Topic -> schema name (for example ``"foxglove.SceneUpdate"``).
        attachments: Name -> (media type, data).
        metadata: Metadata record name -> key/value dict.
        library: The header's library string.
    """

    topics: dict[str, list[tuple[int, Any]]]
    schemas: dict[str, str]
    attachments: dict[str, tuple[str, bytes]]
    metadata: dict[str, dict[str, str]]
    library: str

    def __getitem__(self, key: str):
        return getattr(self, key)


def _json_decoder_factory():
    from mcap.decoder import DecoderFactory

    class JsonDecoderFactory(DecoderFactory):
        def decoder_for(self, message_encoding, schema):
            if message_encoding != "json":
                return None
            return lambda data: json.loads(data)

    return JsonDecoderFactory()


def read_mcap(path: str | Path, *, validate_crcs: bool = True) -> McapContents:
    """Decode a whole MCAP file.

    Args:
        path: The file.
        validate_crcs: Check chunk CRCs while reading.

    Returns:
        The decoded contents (also subscriptable: ``contents["topics"]``).

    Raises:
        mcap.exceptions.McapError: The file is not a complete, valid MCAP (for example no footer).
    """
    from mcap.reader import SeekingReader
    from mcap_protobuf.decoder import DecoderFactory as ProtobufDecoderFactory

    topics: dict[str, list[tuple[int, Any]]] = defaultdict(list)
    schemas: dict[str, str] = {}
    with open(path, "rb") as stream:
        reader = SeekingReader(
            stream,
            validate_crcs=validate_crcs,
            decoder_factories=[ProtobufDecoderFactory(), _json_decoder_factory()],
        )
        library = reader.get_header().library
        if reader.get_summary() is None:
            from mcap.exceptions import McapError

            raise McapError(f"{path}: no summary section (was the recording closed?)")
        for schema, channel, message, decoded in reader.iter_decoded_messages(log_time_order=True):
            topics[channel.topic].append((message.log_time, decoded))
            schemas[channel.topic] = schema.name if schema is not None else ""
        attachments = {a.name: (a.media_type, bytes(a.data)) for a in reader.iter_attachments()}
        metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
    return McapContents(dict(topics), schemas, attachments, metadata, library)


def mcap_log_times(path: str | Path) -> dict[str, list[int]]:
    """Log times [ns] of the messages on each topic, up to the last complete record of the file.

    Reads records in file order without the summary, so a file that was never finished (a hard
    kill left ``<name>.partial``) yields every message of the chunks that reached the disk.

    Args:
        path: The file.

    Returns:
        Topic -> log times [ns], in file order.

    Raises:
        mcap.exceptions.InvalidMagic: The file does not start like an MCAP.
    """
    from mcap.exceptions import InvalidMagic, McapError
    from mcap.records import Channel, Message
    from mcap.stream_reader import StreamReader

    topics: dict[int, str] = {}
    times: dict[str, list[int]] = defaultdict(list)
    with open(path, "rb") as stream:
        try:
            for record in StreamReader(stream).records:
                if isinstance(record, Channel):
                    topics[record.id] = record.topic
                elif isinstance(record, Message):
                    times[topics[record.channel_id]].append(record.log_time)
        except InvalidMagic:
            raise
        except McapError:  # cut short: the rest of the file never reached the disk
            pass
    return dict(times)


@dataclass(frozen=True)
class RrdContents:
    """A summary of an .rrd file's first recording.

    Attributes:
        application_id: The recording's application id.
        recording_id: The recording's id.
        entity_rows: Entity path -> number of rows (temporal and static chunks together).
        entity_components: Entity path -> sorted component column names
            (for example ``"Scalars:scalars"``).
        timelines: Entity path -> sorted timeline names.
        static_entities: Entity paths that hold only static data.
        blueprint_count: Blueprint stores in the file.
        scalars: Entity path -> list of scalar values (only for entities with ``Scalars:scalars``),
            in timeline order.
    """

    application_id: str
    recording_id: str
    entity_rows: dict[str, int]
    entity_components: dict[str, list[str]]
    timelines: dict[str, list[str]]
    static_entities: set[str]
    blueprint_count: int
    scalars: dict[str, list[float]] = field(default_factory=dict)

    def __getitem__(self, key: str):
        return getattr(self, key)


def read_rrd(path: str | Path) -> RrdContents:
    """Read an .rrd file with Rerun's loader and summarize its first recording.

    A file without a footer (a hard kill left ``<name>.partial``) is read up to its last complete
    message; Rerun warns about the missing footer.

    Args:
        path: The file.

    Returns:
        Entity paths with their row counts, components and timelines, and the values of every
        scalar time series.

    Raises:
        ValueError: The file holds no recording.
    """
    import pyarrow as pa

    from rerun.chunk import RrdReader

    reader = RrdReader(str(path))
    recordings = reader.recordings()
    if not recordings:
        raise ValueError(f"{path}: expected at least one recording, found none")
    entry = recordings[0]
    rows: dict[str, int] = defaultdict(int)
    components: dict[str, set[str]] = defaultdict(set)
    timelines: dict[str, set[str]] = defaultdict(set)
    temporal: set[str] = set()
    scalar_parts: dict[str, list[tuple[float, float]]] = defaultdict(list)
    for chunk in reader.stream(store=entry).to_chunks():
        if chunk.is_empty:
            continue
        entity = chunk.entity_path
        rows[entity] += chunk.num_rows
        timelines[entity].update(chunk.timeline_names)
        if not chunk.is_static:
            temporal.add(entity)
        batch = chunk.to_record_batch()
        names = [n for n in batch.schema.names if not n.startswith("rerun.controls")]
        components[entity].update(n for n in names if n not in chunk.timeline_names)
        if "Scalars:scalars" in names:
            index = None
            if chunk.timeline_names:
                column = batch.column(chunk.timeline_names[0])
                # durations as integer nanoseconds: datetime.timedelta cannot hold them exactly
                index = column.cast(pa.int64()).to_pylist() if pa.types.is_duration(column.type) \
                    else column.to_pylist()
            values = batch.column("Scalars:scalars").to_pylist()
            for i, v in enumerate(values):
                key = index[i] if index is not None else i
                scalar_parts[entity].append((key, v[0] if isinstance(v, list) else v))
    scalars = {e: [v for _, v in sorted(parts, key=lambda kv: kv[0])] for e, parts in scalar_parts.items()}
    return RrdContents(
        application_id=entry.application_id,
        recording_id=entry.recording_id,
        entity_rows=dict(rows),
        entity_components={e: sorted(c) for e, c in components.items()},
        timelines={e: sorted(t) for e, t in timelines.items()},
        static_entities=set(rows) - temporal,
        blueprint_count=len(reader.blueprints()),
        scalars=scalars,
    )


def read_rrd_entity(path: str | Path, entity: str) -> dict[str, list]:
    """The values of one entity of an .rrd file's first recording, row by row.

    Args:
        path: The file.
        entity: Entity path, with or without the leading ``/`` (for example ``"world/lumen"``).

    Returns:
        Component column name (for example ``"Mesh3D:vertex_positions"``) -> one Python value per
        row that logged it (usually a list of the row's instances), static rows first, then in
        the order of the first timeline. Absent entity: an empty dict.

    Raises:
        ValueError: The file holds no recording.
    """
    import pyarrow as pa
    from rerun.chunk import RrdReader

    wanted = "/" + entity.lstrip("/")
    reader = RrdReader(str(path))
    recordings = reader.recordings()
    if not recordings:
        raise ValueError(f"{path}: expected at least one recording, found none")
    parts: dict[str, list[tuple[tuple, Any]]] = defaultdict(list)
    for chunk in reader.stream(store=recordings[0]).to_chunks():
        if chunk.is_empty or chunk.entity_path != wanted:
            continue
        batch = chunk.to_record_batch()
        keys = [(0, i) for i in range(batch.num_rows)]
        if chunk.timeline_names:
            column = batch.column(chunk.timeline_names[0])
            times = column.cast(pa.int64()).to_pylist() if pa.types.is_duration(column.type) else column.to_pylist()
            keys = [(1, t) for t in times]
        for name in batch.schema.names:
            if name.startswith("rerun.controls") or name in chunk.timeline_names:
                continue
            parts[name].extend((k, v) for k, v in zip(keys, batch.column(name).to_pylist()) if v is not None)
    return {name: [v for _, v in sorted(rows, key=lambda kv: kv[0])] for name, rows in parts.items()}
