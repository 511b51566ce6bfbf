"""strides.csv text of stored result rows, compiled: the file Arrow's CSV writer
would write from the results table, at a fraction of its cost.

Arrow spends most of a sweep's output time formatting floats; here each float goes
through cpod.sweep.shortest_float, and a value equal to the one above it in its column
(the model parameters, a grid's outer axes) is copied rather than formatted again.
String columns are a few distinct labels per chunk, rendered once in Python and copied
per row.  tests/test_csv_rows.py checks the bytes against Arrow's writer.
"""

from __future__ import annotations

import numpy as np

from cpod.model._jit import compiled
from cpod.sweep.shortest_float import write_float_text

FLOAT = 0
LABEL = 1
MAX_FLOAT_TEXT = 26  # "-0.0000012345678901234567" (25 bytes) and a separator
_NAN_ABOVE = np.uint64(0x7FF0000000000000)  # |bits| above this: NaN
_MAGNITUDE = np.uint64((1 << 63) - 1)


def csv_field(text: str) -> bytes:
    """A string value as Arrow's CSV writer quotes it (quoting style "needed" quotes
    every string, doubling any quote inside)."""
    return ('"' + text.replace('"', '""') + '"').encode()


@compiled
def write_csv_rows(
    bits: np.ndarray,
    label_ids: np.ndarray,
    label_text: np.ndarray,
    label_start: np.ndarray,
    kinds: np.ndarray,
    sources: np.ndarray,
    row_width: int,
    buf: np.ndarray,
) -> int:
    """Write one CSV line per row of ``bits`` (the rows' float64 bits) into ``buf``;
    returns the number of bytes, or -1 if a line of at most ``row_width`` bytes might
    not fit (nothing is ever written past the end of ``buf``).  Output column c is
    float column ``sources[c]`` of the rows where ``kinds[c] == FLOAT`` (a NaN is an
    empty field), else label ``label_ids[row, sources[c]]``: the bytes
    label_text[label_start[id]:label_start[id + 1]]."""
    n_columns = len(kinds)
    last_bits = np.zeros(n_columns, np.uint64)
    last_start = np.full(n_columns, -1, np.int64)
    last_end = np.zeros(n_columns, np.int64)
    pos = 0
    for row in range(bits.shape[0]):
        if pos + row_width > len(buf):
            return -1
        for c in range(n_columns):
            if c > 0:
                buf[pos] = 44  # ','
                pos += 1
            if kinds[c] == FLOAT:
                value = bits[row, sources[c]]
                if (value & _MAGNITUDE) > _NAN_ABOVE:
                    continue
                if last_start[c] >= 0 and value == last_bits[c]:
                    for k in range(last_start[c], last_end[c]):
                        buf[pos] = buf[k]
                        pos += 1
                    continue
                last_bits[c] = value
                last_start[c] = pos
                pos = write_float_text(value, buf, pos)
                last_end[c] = pos
            else:
                label = label_ids[row, sources[c]]
                for k in range(label_start[label], label_start[label + 1]):
                    buf[pos] = label_text[k]
                    pos += 1
        buf[pos] = 10  # '\n'
        pos += 1
    return pos


def csv_lines(
    rows: np.ndarray,
    layout: list[tuple[int, int]],
    label_ids: np.ndarray,
    labels: list[bytes],
) -> memoryview:
    """The CSV lines (no header) of float rows: ``layout`` lists per output column
    (FLOAT, column of rows) or (LABEL, column of label_ids); ``labels`` are the
    rendered fields that label_ids index."""
    rows = np.ascontiguousarray(rows, dtype=np.float64)
    label_ids = np.ascontiguousarray(label_ids, dtype=np.int64).reshape(len(rows), -1)
    kinds = np.array([kind for kind, _ in layout], np.int64)
    sources = np.array([source for _, source in layout], np.int64)
    label_start = np.zeros(len(labels) + 1, np.int64)
    np.cumsum([len(label) for label in labels], out=label_start[1:])
    label_text = np.frombuffer(b"".join(labels) or b"\0", np.uint8)
    longest_label = max((len(label) for label in labels), default=0)
    width = 1 + sum(MAX_FLOAT_TEXT if kind == FLOAT else longest_label + 1 for kind in kinds)
    buf = np.empty(len(rows) * width, np.uint8)
    size = write_csv_rows(
        rows.view(np.uint64), label_ids, label_text, label_start, kinds, sources, width, buf
    )
    if size < 0:
        raise RuntimeError("strides.csv: a line was longer than its bound (a bug in cpod)")
    return memoryview(buf)[:size]
