"""Data out: one flat table per recorded topic, as CSV or Parquet (``analyze_bag.py --export``).

Every topic of the bag becomes one file in the output folder, named after the
topic with its slashes as dots (``/formation1/quad1/odom`` ->
``formation1.quad1.odom.csv``; ROS names hold no dots, so the name is
unambiguous). One row per message, in receive order:

* ``log_time_ns``: when the bag received it [ns since epoch; the recorder's clock,
  sim time in a lockstep run];
* ``stamp_ns``: its ``header.stamp`` [ns], for a type with a top-level ``header``;
* then every field, flattened by its dotted path in the message definition
  (``pose.pose.position.x``); an array's elements are indexed columns
  (``pose.covariance[0]`` .. ``[35]``), a sequence has as many as its longest
  message, empty (null) where a message has fewer; a sequence of messages
  indexes the path of each element (``transforms[0].child_frame_id``).

Columns are read column-wise (:func:`qf_bag.columns.read_columns`) for the
primitives, strings and arrays of primitives; the arrays and sequences of
messages or strings (``/tf``'s transforms, markers, the offsets of a command)
are decoded one message at a time by rosbags, after the same check
(:func:`qf_bag.reader.well_formed`), and their columns come after the others.
So a message that cannot be decoded is skipped exactly as the analysis skips
it, and counted per topic with the reason of the first (:attr:`Export.skipped`);
a topic all of whose messages were skipped, or that has none, still gets its
table, without rows. ``export.json`` beside the tables lists each table's
topic, type, file, rows and columns, and the skipped messages.

Topics are read in passes of at most :data:`GROUP_MESSAGES` messages, each
written before the next is read, which bounds the memory.

pyarrow builds the tables and writes both formats (the choice and its
measurement: docs/performance.md).
"""

from __future__ import annotations

import json
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from enum import StrEnum
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.csv as pa_csv
import pyarrow.parquet as pq
from rosbags.highlevel import AnyReader
from rosbags.interfaces import Nodetype
from rosbags.typesys.store import Typestore

from qf_bag.columns import Column, SkippedMessages, open_bag, read_columns
from qf_bag.errors import BagError
from qf_bag.reader import well_formed

from .errors import InputError

MANIFEST = "export.json"
"""The manifest written beside the tables."""
LOG_TIME = "log_time_ns"
STAMP = "stamp_ns"
NS = 1_000_000_000
GROUP_MESSAGES = 40_000
"""Messages read in one pass over the bag at most (a topic with more is a pass alone):
each pass holds its topics' columns until their tables are written, so this bounds
the memory (docs/performance.md); every pass reads the bag's files once."""


class ExportFormat(StrEnum):
    """A table format of ``--export``."""

    CSV = "csv"
    PARQUET = "parquet"


@dataclass(frozen=True)
class ExportedTable:
    """One topic's table: ``rows`` messages, ``columns`` columns, in ``file``."""

    topic: str
    msgtype: str
    file: Path
    rows: int
    columns: int


@dataclass(frozen=True)
class Export:
    """What :func:`export_bag` wrote, and the messages it skipped.

    :ivar file_notes: bag files read by rosbags because the one-pass scan refused them.
    """

    tables: tuple[ExportedTable, ...]
    manifest: Path
    skipped: SkippedMessages
    file_notes: tuple[str, ...]


def table_name(topic: str, fmt: ExportFormat) -> str:
    """File name of ``topic``'s table: its slashes as dots, the format's suffix."""
    return f"{topic.strip('/').replace('/', '.') or 'root'}.{fmt.value}"


def parse_format(text: str) -> ExportFormat:
    """The format named ``text``.

    :raises InputError: naming the formats known.
    """
    try:
        return ExportFormat(text.lower())
    except ValueError:
        known = ", ".join(f.value for f in ExportFormat)
        raise InputError(f"--export: unknown format {text!r} (expected one of {known})") from None


def export_bag(bag: Path, out: Path, fmt: ExportFormat) -> Export:
    """Write one table per topic of the bag folder ``bag`` into the folder ``out``.

    :param out: created when missing; a table it already holds is never overwritten.
    :raises InputError: when ``bag`` is not a readable bag, or ``out`` is not a folder
        that can be written, or holds a table of this export already.
    """
    bag = Path(bag)
    if not bag.is_dir():
        raise InputError(f"{bag}: no such bag folder")
    try:
        with open_bag(bag) as reader:  # opened once: parsing its metadata costs seconds
            return _export(bag, reader, Path(out), fmt)
    except BagError as error:
        raise InputError(str(error)) from error


def _export(bag: Path, reader: AnyReader, out: Path, fmt: ExportFormat) -> Export:
    types = {c.topic: c.msgtype for c in reader.connections}
    counts: dict[str, int] = {}
    for c in reader.connections:
        counts[c.topic] = counts.get(c.topic, 0) + int(c.msgcount)
    files = {topic: out / table_name(topic, fmt) for topic in types}
    _check_out(out, [*files.values(), out / MANIFEST])

    layout = {t: flat_paths(reader.typestore, m) for t, m in types.items()}
    skipped, notes, tables = SkippedMessages(), [], []
    # topics with fields read one message at a time together: fewer passes of rosbags
    order = sorted(types, key=lambda t: (bool(layout[t].nested), t))
    for group in _groups(order, counts, GROUP_MESSAGES):
        read = read_columns(bag, partial(_selected, {t: layout[t] for t in group}),
                            reader=reader)
        nested, nested_skipped = _nested(
            reader, {t: layout[t].nested for t in group if layout[t].nested})
        for counted in (read.skipped, nested_skipped):  # the groups' topics are disjoint
            for topic, count in counted.counts.items():
                skipped.counts.setdefault(topic, count)  # a topic of both: counted once
                skipped.first.setdefault(topic, counted.first[topic])
        notes += [n for n in read.file_notes if n not in notes]
        for topic in group:
            cols = read.columns.pop(topic, None)  # gone once written: memory of one group
            times, rows = nested.pop(topic, ([], _RowColumns()))
            stamps = np.asarray(times, dtype=np.int64) if cols is None else cols.timestamp_ns
            if cols is not None and topic in layout and layout[topic].nested \
                    and not np.array_equal(np.asarray(times, dtype=np.int64), stamps):
                raise BagError(f"{topic}: its messages read twice differ (a bag being written?)")
            table = _table(stamps, {**(_expand(cols.fields) if cols else {}), **rows.columns})
            _write(table, files[topic], fmt)
            tables.append(ExportedTable(topic, types[topic], files[topic], table.num_rows,
                                        table.num_columns))
    manifest = out / MANIFEST
    manifest.write_text(json.dumps({
        "bag": str(bag), "format": fmt.value,
        "tables": [{"topic": t.topic, "type": t.msgtype, "file": t.file.name, "rows": t.rows,
                    "columns": t.columns} for t in tables],
        "skipped_messages": dict(sorted(skipped.counts.items())),
        "skipped_reasons": {topic: reason for topic, (_, reason) in sorted(skipped.first.items())},
    }, indent=2) + "\n")
    return Export(tuple(tables), manifest, skipped, tuple(notes))


def _selected(layout: dict[str, FlatLayout], topic: str, _msgtype: str) -> tuple[str, ...]:
    """The paths read column-wise from ``topic`` (a :data:`qf_bag.columns.Selector`)."""
    return layout[topic].columnar if topic in layout else ()


def _groups(topics: Sequence[str], counts: dict[str, int], limit: int
            ) -> Iterator[list[str]]:
    """``topics`` in their order, in runs of at most ``limit`` messages (or one topic)."""
    group: list[str] = []
    total = 0
    for topic in topics:
        if group and total + counts[topic] > limit:
            yield group
            group, total = [], 0
        group.append(topic)
        total += counts[topic]
    if group:
        yield group


def _check_out(out: Path, files: Sequence[Path]) -> None:
    """Refuse an output that is not a folder, cannot be made, or would be overwritten."""
    if out.exists() and not out.is_dir():
        raise InputError(f"--export: {out} exists and is not a folder")
    taken = sorted(f.name for f in files if f.exists())
    if taken:
        raise InputError(f"--export: {out} holds {', '.join(taken[:3])}"
                         f"{' and more' if len(taken) > 3 else ''} already; remove them or "
                         "export into another folder")
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / f".{MANIFEST}.probe"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as error:
        raise InputError(f"--export: cannot write into {out}: {error.strerror or error}") \
            from error


# --------------------------------------------------------------------------
# Flattening
# --------------------------------------------------------------------------

@dataclass(frozen=True)
class FlatLayout:
    """How a type's fields become columns.

    :ivar columnar: dotted paths of the leaves read column-wise (primitives, strings,
        arrays and sequences of primitives), in definition order.
    :ivar nested: dotted paths of the arrays and sequences of messages or strings, read
        one message at a time and flattened element by element (their columns come last).
    """

    columnar: tuple[str, ...]
    nested: tuple[str, ...]


def flat_paths(typestore: Typestore, msgtype: str) -> FlatLayout:
    """The columns of ``msgtype`` (:class:`FlatLayout`), from its definition in ``typestore``."""
    columnar: list[str] = []
    nested: list[str] = []

    def walk(name: str, prefix: str) -> None:
        for field, (kind, payload) in typestore.fielddefs[name][1]:
            path = f"{prefix}{field}"
            if kind == Nodetype.NAME:
                walk(payload, f"{path}.")
            elif kind == Nodetype.BASE:
                columnar.append(path)
            elif payload[0][0] == Nodetype.BASE and payload[0][1][0] != "string":
                columnar.append(path)  # an array or a sequence of primitives
            else:
                nested.append(path)

    walk(msgtype, "")
    return FlatLayout(tuple(columnar), tuple(nested))


def _expand(fields: dict[str, Column]) -> dict[str, Any]:
    """Columns with arrays as indexed columns: (N, L) and sequences (object of 1-D)."""
    out: dict[str, Any] = {}
    for path, column in fields.items():
        if column.ndim == 2:
            for k in range(column.shape[1]):
                out[f"{path}[{k}]"] = column[:, k]
        elif column.dtype == object and len(column) and isinstance(column[0], np.ndarray):
            longest = max((len(v) for v in column), default=0)
            for k in range(longest):
                out[f"{path}[{k}]"] = [v[k].item() if len(v) > k else None for v in column]
        else:
            out[path] = column
    return out


def _nested(reader: AnyReader, fields: dict[str, tuple[str, ...]]
            ) -> tuple[dict[str, tuple[list[int], _RowColumns]], SkippedMessages]:
    """Receive times and the flattened ``fields`` (topic -> dotted paths) of the messages
    of those topics that decode (:func:`qf_bag.reader.well_formed`: the same messages as
    :func:`qf_bag.columns.read_columns` keeps), one message at a time; and those skipped."""
    found: dict[str, tuple[list[int], _RowColumns]] = {t: ([], _RowColumns()) for t in fields}
    skipped = SkippedMessages()
    if not fields:
        return found, skipped
    wanted = [c for c in reader.connections if c.topic in found]

    def raw() -> Iterator[tuple[str, str, int, bytes]]:
        for c, t, data in reader.messages(connections=wanted):
            yield c.topic, c.msgtype, t, data

    for topic, msgtype, t, data in well_formed(reader.typestore, raw(), skipped):
        times, columns = found[topic]
        times.append(t)
        message = reader.deserialize(data, msgtype)
        columns.add(leaf for path in fields[topic]
                    for leaf in _flatten(_attribute(message, path), path))
    return found, skipped


def _attribute(message: Any, path: str) -> Any:
    """The field at the dotted ``path`` of a rosbags message."""
    for name in path.split("."):
        message = getattr(message, name)
    return message


def _flatten(value: Any, path: str) -> Iterator[tuple[str, Any]]:
    """(dotted path, primitive) of every leaf of a rosbags message ``value``."""
    if hasattr(value, "__dataclass_fields__"):
        for name in value.__dataclass_fields__:
            if name != "__msgtype__":
                yield from _flatten(getattr(value, name), f"{path}.{name}" if path else name)
    elif isinstance(value, list | tuple | np.ndarray):
        for k, item in enumerate(value):
            yield from _flatten(item, f"{path}[{k}]")
    elif isinstance(value, np.generic):
        yield path, value.item()
    else:
        yield path, value


class _RowColumns:
    """Columns grown one flattened message at a time: a path first seen at row k is
    empty (None) before it, and a row without a path is empty there."""

    def __init__(self) -> None:
        self.columns: dict[str, list[Any]] = {}
        self.rows = 0

    def add(self, leaves: Iterator[tuple[str, Any]]) -> None:
        for name, value in leaves:
            column = self.columns.get(name)
            if column is None:
                column = self.columns[name] = [None] * self.rows
            column.append(value)
        self.rows += 1
        for column in self.columns.values():
            if len(column) < self.rows:
                column.append(None)


def _table(log_time_ns: np.ndarray, columns: dict[str, Any]) -> pa.Table:
    """The table: receive time, header stamp (where there is a header), the fields."""
    data: dict[str, Any] = {LOG_TIME: pa.array(log_time_ns, type=pa.int64())}
    sec, nanosec = columns.get("header.stamp.sec"), columns.get("header.stamp.nanosec")
    if sec is not None and nanosec is not None:
        data[STAMP] = pa.array(np.asarray(sec, dtype=np.int64) * NS
                               + np.asarray(nanosec, dtype=np.int64), type=pa.int64())
    for name, column in columns.items():
        data[name] = _arrow(column.tolist() if isinstance(column, np.ndarray)
                            and column.dtype == object else column)
    return pa.table(data)


def _arrow(column: Any) -> pa.Array:
    """``column`` as an Arrow array; Python ints past int64 (a uint64 session id) as uint64."""
    try:
        return pa.array(column)
    except OverflowError:
        return pa.array(column, type=pa.uint64())


def _write(table: pa.Table, path: Path, fmt: ExportFormat) -> None:
    if fmt == ExportFormat.CSV:
        pa_csv.write_csv(table, path)
    else:
        pq.write_table(table, path)
