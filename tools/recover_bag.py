#!/usr/bin/env python3
"""Rebuild a bag cut short by a crash or a power loss.

    python tools/recover_bag.py BAG

BAG is a bag folder (``bags/RUN``) or one ``.mcap`` file. Every split without a
summary is rebuilt from its complete records (the original is kept beside it as
``<split>.mcap.damaged``) and, for a folder, ``metadata.yaml`` is written over all
splits; a complete bag is left untouched. The work is done by
``qf_bag.recovery.recover_bag``; this script reports what it recovered: messages
per topic, the time span, the bytes dropped at the tail.

A folder that still holds parts (``parts/<name>_<k>.mcap``, the topics a process
recorded itself) was not joined: a run cut short, or a join interrupted. Then the
parts are rebuilt like splits, and the splits and parts joined into one split
(``qf_bag.join.join_bag``); the report says what was rebuilt and joined.

Exit codes: 0 recovered (or complete already), 1 nothing readable, 2 bad
arguments (not a bag folder or ``.mcap`` file, or a bag still being recorded).
"""

from __future__ import annotations

import argparse
import sys
from datetime import UTC, datetime
from pathlib import Path

from qf_bag.errors import BagInUseError, NotABagError
from qf_bag.join import JoinError, JoinReport, JoinStatus, join_bag, join_pending
from qf_bag.recovery import BagReport, SplitReport, SplitStatus, recover_bag

NS = 1e9
"""Nanoseconds per second."""


def _utc(stamp_ns: int) -> str:
    moment = datetime.fromtimestamp(stamp_ns / NS, UTC)
    return moment.isoformat(timespec="milliseconds").replace("+00:00", "Z")


def _span(start_ns: int | None, end_ns: int | None) -> str:
    if start_ns is None or end_ns is None:
        return "no messages"
    return f"{_utc(start_ns)} to {_utc(end_ns)} ({(end_ns - start_ns) / NS:.2f} s)"


def _split_lines(split: SplitReport) -> list[str]:
    lines = [f"  {split.file.name}: {split.status.value}"
             + (f" ({split.reason})" if split.reason else "")]
    if split.status is SplitStatus.COMPLETE:
        lines.append(f"    {split.message_count} messages, {_span(split.start_ns, split.end_ns)}")
        return lines
    if split.status is SplitStatus.REBUILT:
        lines.append(f"    {split.message_count} messages, {_span(split.start_ns, split.end_ns)}")
    lines.append(f"    {split.dropped_bytes} of {split.size} bytes dropped at the tail")
    if split.salvaged:
        lines.append(f"    {split.salvaged} messages taken from a chunk cut short")
    if split.orphans:
        lines.append(f"    {split.orphans} messages dropped: their channel record was lost")
    if split.kept_as is not None:
        lines.append(f"    original kept as {split.kept_as.name}")
    return lines


def render(report: BagReport) -> str:
    """What recovery found and did, for a person."""
    if report.complete:
        head = (f"{report.path}: complete ({len(report.splits)} split(s), "
                f"{report.message_count} messages, {_span(report.start_ns, report.end_ns)}); "
                "left untouched")
        return head
    lines = [f"{report.path}: "
             + ("recovered" if report.readable else "nothing readable; left as it was")]
    for split in report.splits:
        lines += _split_lines(split)
    if report.metadata_written:
        listed = sum(s.status is not SplitStatus.UNREADABLE for s in report.splits)
        lines.append(f"  metadata.yaml written ({listed} split(s), {report.message_count} "
                     f"messages, {_span(report.start_ns, report.end_ns)})")
    lines += _topic_lines(report.message_counts)
    return "\n".join(lines)


def _topic_lines(counts: dict[str, int]) -> list[str]:
    if not counts:
        return []
    width = max(len(topic) for topic in counts)
    return ["  messages per topic:"] + [f"    {topic:<{width}}  {counts[topic]}"
                                        for topic in sorted(counts)]


def render_join(report: JoinReport) -> str:
    """What the join (and the recovery of its inputs) found and did, for a person."""
    if report.status is JoinStatus.UNREADABLE:
        lines = [f"{report.bag}: nothing readable; left as it was"]
        for split in report.recovery:
            lines += _split_lines(split)
        return "\n".join(lines)
    if report.complete:
        return (f"{report.bag}: complete (1 split, {report.message_count} messages, "
                f"{_span(report.start_ns, report.end_ns)}); left untouched")
    lines = [f"{report.bag}: recovered"]
    for split in report.recovery:
        if split.status is not SplitStatus.COMPLETE:
            lines += _split_lines(split)
    if report.status is JoinStatus.JOINED:
        copied, rewritten = report.chunks_copied, report.chunks_rewritten
        lines.append(f"  joined {len(report.inputs)} inputs into {report.output.name}: "
                     f"{report.message_count} messages, {_span(report.start_ns, report.end_ns)}"
                     f"; {copied} chunks copied as they were, {rewritten} rewritten")
        for file in report.renumbered:
            lines.append(f"    {file.name}: its ids clashed with another input's; renumbered")
    if report.status is JoinStatus.RESUMED:
        lines.append(f"  an interrupted join of {report.output.name} finished")
    if report.removed:
        lines.append(f"  {len(report.removed)} joined input(s) removed")
    if report.metadata_written:
        lines.append(f"  metadata.yaml written (1 split, {report.message_count} messages)")
    lines += _topic_lines(dict(report.message_counts))
    return "\n".join(lines)


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=(__doc__ or "").split("\n\n")[0])
    parser.add_argument("bag", type=Path, help="bag folder (bags/<run>) or one .mcap file")
    return parser.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    try:
        if args.bag.is_dir() and join_pending(args.bag):
            joined = join_bag(args.bag)
            text, readable = render_join(joined), joined.readable
        else:
            report = recover_bag(args.bag)
            text, readable = render(report), report.readable
    except (NotABagError, BagInUseError) as error:
        print(f"recover_bag: {error}", file=sys.stderr)
        return 2
    except JoinError as error:
        print(f"recover_bag: not joined: {error}", file=sys.stderr)
        return 1
    print(f"recover_bag: {text}", file=sys.stdout if readable else sys.stderr)
    return 0 if readable else 1


if __name__ == "__main__":
    sys.exit(main())
