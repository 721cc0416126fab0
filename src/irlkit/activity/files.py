"""ActivityWatch export files: JSON (full or single-bucket exports, streamed) and CSV.

JSON exports are streamed with ijson (its C ``yajl2_c`` backend when installed), so a year of
events (about a million) is never held as one document (:mod:`irlkit.activity.reader`). A CSV
file is one bucket: the columns ``timestamp`` and ``duration`` and data keys (``app``, ``title``,
``url``, ``status``, ...). ActivityWatch's web UI writes such files from its Report view,
``timestamp, duration, category, app, title`` (since aw-webui PR 1192, with a header row and
cells that a spreadsheet would read as a formula prefixed with ``'``); its older Report export
had no header and no app (``timestamp, duration, category``) and is refused with a message that
says so. A UTF-8 byte order mark is skipped in both formats.

Every failure names the file: a missing file, a directory, a file that cannot be read, text that
is not UTF-8, a CSV field over :data:`CSV_FIELD_LIMIT` characters, and exports without window
events each have their own message.
"""

from __future__ import annotations

import csv
import os
import re
from collections.abc import Sequence
from pathlib import Path
from typing import IO, Any

import ijson
import numpy as np

from irlkit.activity.buckets import DATA_KEYS, ActivityFormatError, Bucket, TextColumn
from irlkit.activity.reader import make_bucket, read_document
from irlkit.activity.timestamps import check_durations, parse_timestamps

__all__ = [
    "CSV_FIELD_LIMIT",
    "check_window_events",
    "load_export",
    "read_csv_bucket",
    "read_json_export",
]

#: The longest CSV field accepted (characters): the csv module's default limit.
CSV_FIELD_LIMIT = 131_072

_FORMULA_ESCAPED = re.compile(r"^'[ \t\r\n]*[=+\-@]")


def _open(path: str | os.PathLike[str], mode: str, **kw: Any) -> IO[Any]:
    """``open`` with the failure named: missing, a directory, or unreadable."""
    source = str(path)
    try:
        return open(path, mode, **kw)
    except FileNotFoundError:
        raise ActivityFormatError("no such file", source=source) from None
    except IsADirectoryError:
        raise ActivityFormatError(
            "is a directory, not an export file (pass the JSON or CSV files in it)", source=source
        ) from None
    except PermissionError:
        raise ActivityFormatError("cannot be read: permission denied", source=source) from None
    except OSError as e:
        raise ActivityFormatError(f"cannot be read: {e.strerror or e}", source=source) from None


# --- JSON files ---------------------------------------------------------------------------


class _TrackingReader:
    """A binary file that remembers the last chunk read and where it began (lines, columns),
    to turn yajl's error context into a line and column. A UTF-8 byte order mark is skipped."""

    def __init__(self, fh: IO[bytes]) -> None:
        self._fh = fh
        self.offset = 3 if fh.read(3) == b"\xef\xbb\xbf" else 0  # where self.last begins
        fh.seek(self.offset)
        self.last = b""
        self.lines = 0  # newlines before self.last
        self.column = 0  # bytes since the last newline before self.last

    def read(self, n: int = -1) -> bytes:
        data = self._fh.read(n)
        if n != 0:
            prev = self.last
            nl = prev.rfind(b"\n")
            self.offset += len(prev)
            self.lines += prev.count(b"\n")
            self.column = len(prev) - nl - 1 if nl >= 0 else self.column + len(prev)
            self.last = data
        return data

    def locate(self, message: bytes) -> tuple[int, int] | None:
        """``(line, column)`` (1-based) of yajl's verbose error ``message`` in the last chunk.

        yajl prints 40 characters before and 30 after the error in the chunk it was given
        (newlines shown as spaces), the error at character 40; find where that context occurs.
        """
        lines = message.split(b"\n")
        if len(lines) < 3 or lines[2].find(b"^") != 40:
            return None
        context = lines[1]
        if len(context) < 40:  # an error past the end of the text (premature EOF)
            if context.strip() or self.last:
                return None
            k = 0
        else:
            chunk = self.last.translate(_NEWLINES_AS_SPACES)
            after = context[40:]
            hits = []
            k = chunk.find(after) if len(after) >= 30 else len(chunk) - len(after)
            while 0 <= k <= len(chunk) - len(after):
                before = chunk[max(k - 30, 0) : k]
                if context[:40] == b" " * (40 - len(before)) + before and chunk[k:].startswith(
                    after
                ):
                    hits.append(k)
                if len(after) < 30:
                    break
                k = chunk.find(after, k + 1)
            if len(hits) != 1:
                return None
            k = max(hits[0] - 1, 0)  # yajl stops just past the offending character
        raw = self.last
        nl = raw.rfind(b"\n", 0, k)
        if nl >= 0:
            return self.lines + raw.count(b"\n", 0, k) + 1, k - nl
        return self.lines + 1, self.column + k + 1


_NEWLINES_AS_SPACES = bytes.maketrans(b"\n\r", b"  ")


def _json_error(reader: _TrackingReader, err: Exception, source: str) -> ActivityFormatError:
    raw = err.args[0] if err.args else ""
    message = raw if isinstance(raw, bytes) else str(raw).encode("utf-8", "surrogateescape")
    reason = message.split(b"\n", 1)[0].decode("utf-8", "replace").rstrip(".") or "invalid JSON"
    pos = reader.locate(message)
    kind = "not UTF-8 text" if "UTF8" in reason else "malformed JSON"
    where = f" at line {pos[0]}, column {pos[1]}" if pos else f" near byte {reader.offset}"
    return ActivityFormatError(f"{kind}{where}: {reason}", source=source)


def read_json_export(path: str | os.PathLike[str]) -> list[Bucket]:
    """The buckets of one JSON export file, streamed (see the module docstring)."""
    source = str(path)
    with _open(path, "rb") as fh:
        reader = _TrackingReader(fh)
        tokens = ijson.basic_parse(reader, use_float=True)
        try:
            buckets = read_document(tokens, source)
            next(tokens, None)  # the end: yajl reports trailing garbage here
        except ijson.JSONError as e:
            raise _json_error(reader, e, source) from None
    return buckets


def _csv_rows(path: Path, source: str) -> tuple[list[str], list[list[str]]]:
    """The header and rows of a CSV file, failures named (encoding, field size, syntax)."""
    with _open(path, "r", newline="", encoding="utf-8-sig") as fh:
        reader = csv.reader(fh)
        try:
            header = next(reader, None)
            if header is None:
                raise ActivityFormatError("the CSV file is empty", source=source)
            rows = list(reader)
        except UnicodeDecodeError as e:
            raise ActivityFormatError(
                f"not UTF-8 text (byte {e.start} of a read chunk is {e.object[e.start]:#04x}); "
                "save the file as UTF-8",
                source=source,
            ) from None
        except csv.Error as e:
            if "field larger than field limit" in str(e):
                raise ActivityFormatError(
                    f"line {reader.line_num}: a field is longer than {CSV_FIELD_LIMIT} characters",
                    source=source,
                ) from None
            raise ActivityFormatError(
                f"line {reader.line_num}: not valid CSV ({e})", source=source
            ) from None
    return [h.strip() for h in header], rows


def read_csv_bucket(path: str | os.PathLike[str]) -> Bucket:
    """One bucket from a CSV export (module docstring).

    The bucket id is the file name's stem; its type is inferred from the columns (``app`` ->
    ``currentwindow``, ``url`` -> ``web.tab.current``, ``status`` -> ``afkstatus``).
    """
    path = Path(path)
    source = str(path)
    header, rows = _csv_rows(path, source)
    bid = path.stem
    if "timestamp" not in header and header:
        try:
            parse_timestamps(header[:1], source=source, bucket=bid)
        except ActivityFormatError:
            pass
        else:
            raise ActivityFormatError(
                "a CSV without a header row: the web UI's older Report export (timestamp, "
                "duration, category) holds ActivityWatch's categories, not apps; export the "
                "buckets as JSON (Raw Data > Export all buckets) instead",
                source=source,
            )
    for key in ("timestamp", "duration"):
        if key not in header:
            raise ActivityFormatError("missing column", source=source, bucket=bid, field_name=key)
    if not rows:
        raise ActivityFormatError("the export has no events", source=source, bucket=bid)
    cols = {h: j for j, h in enumerate(header)}
    width = len(header)
    for i, r in enumerate(rows):
        if len(r) != width:
            raise ActivityFormatError(
                f"row has {len(r)} fields; the header has {width}",
                source=source,
                bucket=bid,
                index=i,
            )
    start, off = parse_timestamps([r[cols["timestamp"]] for r in rows], source=source, bucket=bid)
    raw_dur = []
    for i, r in enumerate(rows):
        try:
            raw_dur.append(float(r[cols["duration"]]))
        except ValueError:
            raise ActivityFormatError(
                f"{r[cols['duration']][:80]!r} is not a number",
                source=source,
                bucket=bid,
                index=i,
                field_name="duration",
            ) from None
    dur = np.array(raw_dur, dtype=np.float64)
    check_durations(dur, source=source, bucket=bid)

    def cell(s: str) -> str:  # the web UI's formula escape undone
        return s[1:] if s.startswith("'") and _FORMULA_ESCAPED.match(s) else s

    data = {
        k: TextColumn.from_strings(cell(r[cols[k]]) for r in rows) for k in DATA_KEYS if k in cols
    }
    if "app" in cols:
        btype = "currentwindow"
    elif "url" in cols:
        btype = "web.tab.current"
    elif "status" in cols:
        btype = "afkstatus"
    else:
        btype = "unknown"
    return make_bucket(bid, btype, "", start, dur, off, data)


def check_window_events(buckets: Sequence[Bucket], source: str) -> None:
    """Raise, naming ``source``, when no bucket holds window events (``currentwindow``)."""
    if any(b.type == "currentwindow" and b.n_events for b in buckets):
        return
    found = ", ".join(f"{b.id} ({b.type}, {b.n_events} events)" for b in buckets) or "none"
    raise ActivityFormatError(
        f"no window events (a bucket of type 'currentwindow' with events); its buckets: {found}",
        source=source,
    )


def load_export(
    paths: str | os.PathLike[str] | Sequence[str | os.PathLike[str]],
    *,
    require_windows: bool = True,
) -> list[Bucket]:
    """Read one or more export files (JSON full or single-bucket exports, or CSV bucket exports).

    With ``require_windows`` they must together hold window events (:func:`check_window_events`).
    """
    if isinstance(paths, str | os.PathLike):
        paths = [paths]
    buckets: list[Bucket] = []
    for p in paths:
        path = Path(p)
        if path.suffix.lower() == ".csv":
            buckets.append(read_csv_bucket(path))
        else:
            buckets.extend(read_json_export(path))
    source = ", ".join(map(str, paths))
    if not buckets or all(b.n_events == 0 for b in buckets):
        raise ActivityFormatError("the export has no events", source=source)
    if require_windows:
        check_window_events(buckets, source)
    return buckets
