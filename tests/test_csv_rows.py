"""strides.csv text: the compiled shortest-float formatter and row writer against
Arrow's CSV writer (the reference the files used to come from) and against the
definition of shortest round-trip text."""

import io
import math
import zlib

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.csv as pa_csv
import pyarrow.parquet as pq
import pytest
from numba import njit

from cpod.sim import codes
from cpod.sim.options import StrideOptions
from cpod.sweep.csv_rows import csv_field
from cpod.sweep.points import N_INPUT
from cpod.sweep.shortest_float import write_float_text
from cpod.sweep.storage import CSV, PARQUET
from cpod.sweep.table import N_ROW, ROW_COLUMN, SCHEMA, csv_header, strides_csv, strides_table
from cpod.sweep.table_files import CsvPiece, TableWriter
from cpod.sweep.worker import failed_rows, simulate_chunk
from tests.conftest import table2_domain_sample


@njit  # (not cached: a cache here would keep an old copy of write_float_text)
def _format_each(bits, buf, ends):
    pos = 0
    for i in range(len(bits)):
        pos = write_float_text(bits[i], buf, pos)
        ends[i] = pos


def formatted(values: np.ndarray) -> list[str]:
    values = np.ascontiguousarray(values, dtype=np.float64)
    buf = np.zeros(len(values) * 25 + 1, np.uint8)
    ends = np.zeros(len(values), np.int64)
    _format_each(values.view(np.uint64), buf, ends)
    text = buf.tobytes().decode()
    starts = np.concatenate([[0], ends[:-1]])
    return [text[a:b] for a, b in zip(starts, ends, strict=True)]


def arrow_text(values: np.ndarray) -> list[str]:
    return pc.cast(pa.array(values), pa.string()).to_pylist()


def hard_cases() -> np.ndarray:
    """Every power of 2 and of 10, the extremes, subnormals, neighbours of round
    numbers (where the shortest text is hardest to find)."""
    powers = np.concatenate([2.0 ** np.arange(-1074, 1024), 10.0 ** np.arange(-323, 309)])
    edges = np.array([5e-324, 2.2250738585072014e-308, 2.225073858507201e-308,
                      1.7976931348623157e308, 0.1, 0.2, 0.3, 1 / 3, 2 / 3, 9007199254740993.0,
                      1e21, 1e22, 1e23, 5e-7, 1e-6, 9.999999999999999e9, 1e10, 123456789.0,
                      0.000015])  # fmt: skip
    near = np.concatenate([np.nextafter(powers, np.inf), np.nextafter(powers, -np.inf)])
    values = np.concatenate([powers, edges, near])
    values = values[np.isfinite(values) & (values != 0)]
    return np.concatenate([values, -values])


def random_floats(n: int, seed: int) -> np.ndarray:
    """Uniform over bit patterns (every exponent alike), plus numbers of few digits."""
    rng = np.random.default_rng(seed)
    bits = rng.integers(0, 2**64 - 1, n, dtype=np.uint64, endpoint=True)
    values = bits.view(np.float64)
    values = values[np.isfinite(values)]
    short = np.round(rng.standard_normal(n) * 1e4) / 10.0 ** rng.integers(0, 9, n)
    return np.concatenate([values, short])


CASES = {"hard": hard_cases(), "random": random_floats(300_000, 1)}


@pytest.mark.parametrize("case", CASES)
def test_float_text_reads_back_exactly_and_is_the_shortest(case):
    values = CASES[case]
    texts = formatted(values)
    assert all(float(t) == v for t, v in zip(texts, values, strict=True))
    # Python's repr is the shortest round-trip text (closest to the float among the
    # shortest); same digits, same decimal exponent.
    for text, value in zip(texts, values, strict=True):
        assert _digits_and_exponent(text) == _digits_and_exponent(repr(float(value)))


def _digits_and_exponent(text: str) -> tuple[str, int]:
    mantissa, _, exp = text.lstrip("-").partition("e")
    whole, _, fraction = mantissa.partition(".")
    digits = (whole + fraction).lstrip("0")
    exponent = (int(exp) if exp else 0) + len(whole) - 1 - (len(whole + fraction) - len(digits))
    return digits.rstrip("0"), exponent if digits else 0


@pytest.mark.parametrize("seed", [2, 3])
def test_float_text_is_arrows(seed):
    values = np.concatenate([hard_cases(), random_floats(300_000, seed)])
    assert formatted(values) == arrow_text(values)


def test_longest_texts_fit_their_bound():
    """25 bytes at most: 17 digits after "-0.00000", or with a 3-digit exponent."""
    longest = np.array([-1.2345678901234567e-06, -1.2345678901234567e-308])
    assert [len(t) for t in formatted(longest)] == [25, 24]
    assert max(len(t) for t in formatted(random_floats(100_000, 4))) <= 25
    rows = np.full((50, N_ROW), -1.2345678901234567e-06)  # every float field at its longest
    rows[:, ROW_COLUMN[codes.STATUS]] = codes.ERROR
    rows[:, ROW_COLUMN[codes.ERR_CODE]] = codes.ERR_STEP_TOO_SMALL
    lines = bytes(strides_csv(rows, StrideOptions())).splitlines()
    assert len(lines) == 50 and lines[0].startswith(b"-0.0000012345678901234567,")


def test_bits_given_as_signed_integers_are_the_same_float():
    buf = np.zeros(32, np.uint8)
    bits = int(np.array([-1e300]).view(np.int64)[0])
    end = write_float_text(bits, buf, 0)
    assert bytes(buf[:end]) == b"-1e+300"


def test_zero_and_infinities_as_arrow_writes_them():
    values = np.array([0.0, -0.0, math.inf, -math.inf])
    assert formatted(values) == arrow_text(values) == ["0", "-0", "inf", "-inf"]


def _arrow_csv(rows: np.ndarray, options: StrideOptions) -> bytes:
    sink = io.BytesIO()
    writer = pa_csv.CSVWriter(
        sink, SCHEMA, write_options=pa_csv.WriteOptions(quoting_style="needed")
    )
    writer.write_table(strides_table(rows, options).cast(SCHEMA))
    writer.close()
    return sink.getvalue()


@pytest.fixture(scope="module")
def mixed_rows() -> np.ndarray:
    """Simulated strides of every common status, rows of a failed worker (NaN), and
    a stride whose solver failed (a message with its time), with varied parameters."""
    rng = np.random.default_rng(3)
    ics = table2_domain_sample(600, seed=3)
    params = np.column_stack([
        rng.choice([1.5, 3.0], len(ics)), np.full(len(ics), 0.19),
        rng.choice([2.7859, 1e-3], len(ics)), np.full(len(ics), 9.81),
    ])  # fmt: skip
    inputs = np.column_stack([ics, params])
    rows = simulate_chunk(0, inputs, StrideOptions().as_array(), "fast").rows
    rows = np.concatenate([rows, failed_rows(inputs[:3])])
    rows[-1, ROW_COLUMN[codes.ERR_CODE]] = codes.ERR_STEP_TOO_SMALL
    rows[-1, ROW_COLUMN[codes.ERR_TIME]] = 0.0123
    rows[5, 0] = -0.0
    rows[6, ROW_COLUMN[codes.E0]] = math.inf
    return rows


@pytest.mark.parametrize("toe_to_rolling", [False, True])
def test_csv_lines_are_arrows_bytes(mixed_rows, toe_to_rolling):
    options = StrideOptions(toe_to_rolling=toe_to_rolling)
    statuses = set(mixed_rows[:, ROW_COLUMN[codes.STATUS]].astype(int))
    assert {codes.OK, codes.INFEASIBLE, codes.ERROR} <= statuses
    ours = csv_header() + bytes(strides_csv(mixed_rows, options))
    assert ours == _arrow_csv(mixed_rows, options)


def test_quoted_fields_as_arrow_quotes_them():
    texts = ["ok", "", 'say "stop", then go', "a,b"]
    sink = io.BytesIO()
    pa_csv.write_csv(
        pa.table({"s": texts}),
        sink,
        write_options=pa_csv.WriteOptions(include_header=False, quoting_style="needed"),
    )
    assert sink.getvalue() == b"".join(csv_field(t) + b"\n" for t in texts)


@pytest.mark.parametrize("pieces", [1, 7, 600])
@pytest.mark.parametrize("text_from", ["parent", "bytes", "file"])
def test_files_do_not_depend_on_how_rows_arrive(
    mixed_rows, tmp_path, monkeypatch, pieces, text_from
):
    """Rows in any pieces, their CSV text made here, sent as bytes or left in a file
    by a worker: the same strides.csv (Arrow's bytes) and strides.parquet, whose row
    groups (here of 64 rows, each filled from several pieces) hold the rows' table."""
    import cpod.sweep.table_files as table_files

    monkeypatch.setattr(table_files, "BLOCK_ROWS", 64)
    options = StrideOptions()
    writer = TableWriter(tmp_path, options)
    for i, part in enumerate(np.array_split(mixed_rows, pieces)):
        text = None if text_from == "parent" else bytes(strides_csv(part, options))
        if text_from == "file":
            (tmp_path / f"piece-{i}").write_bytes(text)
            text = CsvPiece(tmp_path / f"piece-{i}", zlib.crc32(text))
        writer.feed(part, text)
        assert not isinstance(text, CsvPiece) or not text.path.exists()
    counts, digests = writer.finish()
    assert (tmp_path / CSV).read_bytes() == _arrow_csv(mixed_rows, options)
    assert sum(counts.values()) == len(mixed_rows)
    parquet = pq.ParquetFile(tmp_path / PARQUET)
    assert parquet.metadata.num_row_groups == -(-len(mixed_rows) // 64)
    assert parquet.read().equals(strides_table(mixed_rows, options).cast(SCHEMA))
    single = tmp_path / "whole"
    single.mkdir()
    whole = TableWriter(single, options)
    whole.feed(mixed_rows)
    assert whole.finish()[1] == digests
    assert (single / PARQUET).read_bytes() == (tmp_path / PARQUET).read_bytes()
    assert digests == {
        name: {
            "crc32": f"{zlib.crc32((tmp_path / name).read_bytes()):08x}",
            "bytes": (tmp_path / name).stat().st_size,
        }
        for name in (CSV, PARQUET)
    }


def test_string_dictionaries_hold_each_text_once(mixed_rows):
    """Rows of failed workers share one message: a dictionary holding it twice makes
    Arrow write part of a Parquet page from uninitialised memory."""
    rows = np.concatenate([mixed_rows, failed_rows(mixed_rows[:5, :N_INPUT])])
    table = strides_table(rows, StrideOptions())
    for name in ("status", "phases", "stride_class", "message"):
        dictionary = table.column(name).chunk(0).dictionary.to_pylist()
        assert len(dictionary) == len(set(dictionary)), name
    messages = table.cast(SCHEMA).column("message").to_pylist()[-5:]
    assert len(set(messages)) == 1 and "failed on this stride" in messages[0]


@pytest.mark.parametrize("kernel_copies", ["all", "part", "none", "part, then fails"])
def test_csv_lines_from_files_whatever_the_kernel_copies(
    mixed_rows, tmp_path, monkeypatch, kernel_copies
):
    """copy_file_range may copy all, part or none of a worker's CSV lines (another
    file system, an old kernel): the rest is written, and the digest is the file's."""
    import os

    real = os.copy_file_range
    calls = []

    def copy(src, dst, count, offset_src=None, offset_dst=None):
        calls.append(count)
        if kernel_copies == "none":
            raise OSError(38, "Function not implemented")
        if kernel_copies != "all" and len(calls) > 1:
            if kernel_copies == "part":
                return 0
            raise OSError(18, "Invalid cross-device link")
        return real(src, dst, min(count, 1000) if kernel_copies != "all" else count, offset_src)

    monkeypatch.setattr(os, "copy_file_range", copy)
    options = StrideOptions()
    writer = TableWriter(tmp_path, options)
    for i, part in enumerate(np.array_split(mixed_rows, 3)):
        text = bytes(strides_csv(part, options))
        (tmp_path / f"piece-{i}").write_bytes(text)
        writer.feed(part, CsvPiece(tmp_path / f"piece-{i}", zlib.crc32(text)))
    _, outputs = writer.finish()
    text = (tmp_path / CSV).read_bytes()
    assert text == _arrow_csv(mixed_rows, options)
    assert outputs[CSV] == {"crc32": f"{zlib.crc32(text):08x}", "bytes": len(text)}
