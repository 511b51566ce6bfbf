"""Chunk files and temporary files of a sweep's output folder (cpod.sweep.storage)."""

import numpy as np
import pytest

from cpod.sweep.storage import (
    ChunkStore,
    discard,
    read_rows,
    remove_unfinished,
    set_aside,
    unfinished_path,
    write_rows,
)
from cpod.sweep.table import N_ROW


@pytest.fixture
def rows() -> np.ndarray:
    values = np.random.default_rng(0).normal(size=(37, N_ROW))
    values[3, 5] = np.nan
    return values


def test_rows_files_are_npy_files_read_back_exactly(tmp_path, rows):
    path = tmp_path / "r.npy"
    with open(path, "wb") as handle:
        write_rows(handle, rows)
    assert np.array_equal(np.load(path), rows, equal_nan=True)
    back = read_rows(path, len(rows))
    assert np.array_equal(back, rows, equal_nan=True)
    assert back.flags.writeable and back.flags.c_contiguous  # as the CSV writer takes
    back[0, 0] = 1e300  # copy-on-write: the file is not changed
    assert np.array_equal(np.load(path), rows, equal_nan=True)


def test_rows_files_that_are_not_exactly_the_chunk_are_refused(tmp_path, rows):
    path = tmp_path / "r.npy"
    with open(path, "wb") as handle:
        write_rows(handle, rows)
    whole = path.read_bytes()
    assert read_rows(path, len(rows) - 1) is None  # another chunk's shape
    for damaged in (b"", whole[:100], whole[:-8], whole + b"\0"):
        path.write_bytes(damaged)
        assert read_rows(path, len(rows)) is None
    assert read_rows(tmp_path / "missing.npy", len(rows)) is None


def test_a_chunk_a_power_cut_emptied_or_cut_short_is_computed_again(tmp_path, rows):
    """Chunk files are not flushed one by one: after a power cut a chunk may be found
    empty or short; it is dropped, and its rows count as missing."""
    store = ChunkStore(tmp_path)
    store.start({"config_hash": "x"})
    for start in (0, 37, 74):
        store.save(start, rows)
    assert store.missing(111) == []
    store.path(37, 74).write_bytes(b"")
    path = store.path(74, 111)
    path.write_bytes(path.read_bytes()[:-1])
    assert store.missing(111) == [(37, 111)]
    assert [start for start, _, _ in store.ranges()] == [0]
    assert np.array_equal(store.load(0, 37), rows, equal_nan=True)


def test_temporary_files_left_by_a_killed_run_are_removed(tmp_path):
    store = ChunkStore(tmp_path)
    store.start({"config_hash": "x"})
    left = unfinished_path(store.dir, "csv", 0, 10)
    left.write_bytes(b"1,2\n")
    store.save(0, np.zeros((10, N_ROW)))
    remove_unfinished(store.dir)
    assert sorted(p.name for p in store.dir.iterdir()) == [
        "plan.json",
        "rows-000000000000-000000000010.npy",
    ]


def test_replaced_results_are_set_aside_at_once_and_discarded_later(tmp_path):
    (tmp_path / "strides.csv").write_text("old")
    (tmp_path / "chunks").mkdir()
    (tmp_path / "chunks" / "rows-1-2.npy").write_bytes(b"old")
    aside = set_aside([tmp_path / "strides.csv", tmp_path / "chunks", tmp_path / "none"])
    assert len(aside) == 2 and all(p.name.startswith(".replaced-") for p in aside)
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(p.name for p in aside)
    discard(aside)
    assert list(tmp_path.iterdir()) == []
    # what a run killed before discarding them had set aside
    (tmp_path / ".replaced-strides.csv.abc.tmp").write_text("old")
    (tmp_path / ".replaced-chunks.abc.tmp").mkdir()
    (tmp_path / "keep.tmp").write_text("a user's")
    remove_unfinished(tmp_path, ".replaced-")
    assert [p.name for p in tmp_path.iterdir()] == ["keep.tmp"]


def test_a_chunk_damaged_in_place_is_computed_again(tmp_path, rows):
    """A chunk of the right size whose header or data are not what was written (a
    power cut's zeroed blocks) fails its size, header or CRC-32 check."""
    store = ChunkStore(tmp_path)
    store.start({"config_hash": "x"})
    for start in (0, 37, 74):
        store.save(start, rows)
    whole = store.path(0, 37).read_bytes()
    store.path(0, 37).write_bytes(bytes(len(whole)))  # all zeros
    damaged = bytearray(whole)
    damaged[200:208] = bytes(8)  # one value of the data
    store.path(37, 74).write_bytes(bytes(damaged))
    assert store.missing(111) == [(0, 74)]
    assert [start for start, _, _ in store.ranges()] == [74]


def test_a_new_sweep_clears_cpods_leftovers_and_refuses_anything_else(tmp_path, rows):
    """Chunks whose plan is gone (a run killed while removing them) are not taken for
    a new sweep's; a file that is not cpod's stops it, untouched."""
    store = ChunkStore(tmp_path)
    store.start({"config_hash": "old"})
    store.save(0, rows)
    store.plan_path.unlink()
    ChunkStore(tmp_path).start({"config_hash": "new"})
    assert [p.name for p in store.dir.iterdir()] == ["plan.json"]
    assert store.missing(37) == [(0, 37)]
    (store.dir / "notes.txt").write_text("a user's")
    with pytest.raises(ValueError, match="notes.txt is not a file of cpod's"):
        ChunkStore(tmp_path).start({"config_hash": "newer"})
    assert (store.dir / "notes.txt").read_text() == "a user's"


def test_removing_the_chunks_leaves_nothing_half_removed(tmp_path, rows):
    store = ChunkStore(tmp_path)
    store.start({"config_hash": "x"})
    store.save(0, rows)
    store.remove()
    assert list(tmp_path.iterdir()) == []
