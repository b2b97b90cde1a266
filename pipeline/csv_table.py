"""CSV tables read in bulk, for the readers of pipeline.io and pipeline.boards.

The whole file is read at once: a plain one (no quotes, rows as long as the header) by one
split of its text, any other through the csv module; each numeric column is converted with one
numpy call, and a bad value is an InputError naming the file, line and column.
"""

import csv
import math
from io import StringIO
from itertools import repeat
from pathlib import Path

import numpy as np

from pipeline.errors import InputError


def read_text(path):
    """The whole file as text; utf-8-sig: spreadsheet programs write a byte order mark."""
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        raise InputError(f"{path}: cannot open ({exc.strerror})") from exc
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise InputError(f"{path}: not UTF-8 text (byte {exc.start}); save it as UTF-8 "
                         "CSV") from exc


def split_plain(text):
    """(header, columns as lists) of CSV text that needs no csv module: no quotes, no NUL,
    no old Mac line ends, every row as long as the header. None otherwise. One split of the
    whole body instead of a list per row: 3 x faster for 90,000 rows."""
    text = text.replace("\r\n", "\n")
    if '"' in text or "\r" in text or "\0" in text:
        return None
    lines = list(filter(None, text.split("\n")))  # blank lines skipped, as csv.reader does
    if not lines:
        return [], []
    commas = lines[0].count(",")
    if set(map(str.count, lines, repeat(","))) != {commas}:
        return None
    fields = ",".join(lines[1:]).split(",") if len(lines) > 1 else []
    width = commas + 1
    return lines[0].split(","), [fields[k::width] for k in range(width)]


def split_csv(path, text):
    """(header, columns as lists) through the csv module: short rows padded with empty
    values (like DictReader), long ones cut to the header."""
    try:
        records = list(filter(None, csv.reader(StringIO(text, newline=""))))
    except csv.Error as exc:
        raise InputError(f"{path}: not a readable CSV ({exc})") from exc
    if not records:
        return [], []
    width = len(records[0])
    rows = records[1:]
    if set(map(len, rows)) - {width}:
        rows = [(r + [""] * (width - len(r)))[:width] for r in rows]
    return records[0], [list(col) for col in zip(*rows)] if rows else [[]] * width


def read_table(path, required, numeric=()):
    """({column: list of str}, number of rows) of a CSV file read in bulk: blank lines
    skipped, names stripped; numbers keep their spaces (float() ignores them)."""
    path = Path(path)
    text = read_text(path)
    header, columns = split_plain(text) or split_csv(path, text)
    header = [h.strip() for h in header]
    missing = [c for c in required if c not in header]
    if missing:
        raise InputError(f"{path}: missing column(s) {', '.join(missing)}; "
                         f"the header must start with {','.join(required)}")
    n = len(columns[0]) if columns else 0
    return {name: col if name in numeric else list(map(str.strip, col))
            for name, col in zip(header, columns)}, n


def record_line(path, record):
    """The physical line of data record `record` (0-based), for messages."""
    with open(path, newline="", encoding="utf-8-sig") as handle:
        reader = csv.reader(handle)
        count = -1  # the header
        for row in reader:
            if row:
                if count == record:
                    return reader.line_num
                count += 1
    return record + 2


def numbers(path, table, key, optional=False):
    """Column `key` as floats (NaN where empty and optional); InputError naming the line of
    the first bad value."""
    text = table.get(key)
    n = len(next(iter(table.values())))
    if text is None or text.count("") == n:
        if optional:
            return np.full(n, math.nan)
        if text is None:
            raise InputError(f"{path}: missing column {key}")
    try:  # the common case in one call: every value a number, or none given
        values = np.array(text, dtype=float)
        empty = np.zeros(n, bool)
    except ValueError:
        empty = np.array([not t.strip() for t in text], bool)
        values = np.array([_float(path, i, key, t) for i, t in enumerate(text)])
    if empty.any() and not optional:
        line = record_line(path, int(np.argmax(empty)))
        raise InputError(f"{path}:{line}: column {key} is empty")
    bad = ~np.isfinite(values) & ~empty
    if bad.any():
        i = int(np.argmax(bad))
        raise InputError(f"{path}:{record_line(path, i)}: column {key} is not finite "
                         f"({text[i].strip()!r})")
    if optional and (values <= 0).any():
        i = int(np.argmax(values <= 0))
        raise InputError(f"{path}:{record_line(path, i)}: standard deviation {key} must be "
                         f"positive ({text[i].strip()!r})")
    return values


def _float(path, record, key, text):
    if not text.strip():
        return math.nan
    try:
        return float(text)
    except ValueError:
        raise InputError(f"{path}:{record_line(path, record)}: column {key} is not a number "
                         f"({text.strip()!r})") from None


def first_duplicate(keys):
    seen = set()
    for i, key in enumerate(keys):
        if key in seen:
            return i
        seen.add(key)
    return None


def record_lines(path):
    """The physical line of every data record (blank lines skipped), for messages."""
    with open(path, newline="", encoding="utf-8-sig") as handle:
        reader = csv.reader(handle)
        return [reader.line_num for row in reader if row][1:]
