"""wtftc._store: content-addressed JSON records and the deferred writes of the CLI's planning."""

from __future__ import annotations

import pytest

from wtftc import _store


def test_a_record_reads_back_only_under_its_key_and_format(tmp_path):
    p = tmp_path / "r.json"
    _store.write_record(p, "k1", 1, [0.1, 1e-300, 123456789.123456789])
    assert _store.read_record(p, "k1", 1) == [0.1, 1e-300, 123456789.123456789]  # floats bit for bit
    assert _store.read_record(p, "k2", 1) is None
    assert _store.read_record(p, "k1", 2) is None
    assert _store.read_record(tmp_path / "missing.json", "k1", 1) is None
    p.write_text("{not json")
    assert _store.read_record(p, "k1", 1) is None


def test_an_unwritable_folder_is_no_error(tmp_path):
    f = tmp_path / "file"
    f.write_text("")
    _store.write_record(f / "sub" / "r.json", "k", 1, 1.0)  # a file where the folder should be
    assert not (f / "sub").exists()


def test_deferred_writes_are_made_at_a_normal_end_and_dropped_on_an_error(tmp_path):
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    with _store.deferred_writes():
        _store.write_record(a, "k", 1, 1.0)
        assert not a.exists()  # held
    assert _store.read_record(a, "k", 1) == 1.0
    with pytest.raises(RuntimeError), _store.deferred_writes():
        _store.write_record(b, "k", 1, 2.0)
        raise RuntimeError("refused")
    assert not b.exists()
    _store.write_record(b, "k", 1, 3.0)  # outside any block: at once
    assert _store.read_record(b, "k", 1) == 3.0


def test_nested_deferred_writes_wait_for_the_outer_block(tmp_path):
    p = tmp_path / "n.json"
    with pytest.raises(ValueError), _store.deferred_writes():
        with _store.deferred_writes():
            _store.write_record(p, "k", 1, 1.0)
        assert not p.exists()  # handed to the outer block
        raise ValueError
    assert not p.exists()


def test_kept_returns_the_parsed_record_and_recomputes_anything_it_does_not_accept(tmp_path):
    """_store.kept: a record ``parse`` accepts is returned without computing; a missing, foreign or
    malformed one is computed, stored as ``encode`` writes it, and returned as computed."""
    path = tmp_path / "r.json"
    calls = []

    def compute():
        calls.append(1)
        return (1.5, 2.5)

    def parse(v):
        return float(v["a"]), float(v["b"])  # TypeError on a list

    def encode(v):
        return {"a": v[0], "b": v[1]}

    assert _store.kept(path, "k", 1, compute, parse, encode) == (1.5, 2.5) and len(calls) == 1  # missing
    assert _store.read_record(path, "k", 1) == {"a": 1.5, "b": 2.5}  # stored as encoded
    assert _store.kept(path, "k", 1, compute, parse, encode) == (1.5, 2.5) and len(calls) == 1  # read back
    _store.write_record(path, "k", 1, [1.0, 2.0])  # malformed: parse raises TypeError
    assert _store.kept(path, "k", 1, compute, parse, encode) == (1.5, 2.5) and len(calls) == 2
    _store.write_record(path, "other", 1, {"a": 7.0, "b": 8.0})  # foreign
    assert _store.kept(path, "k", 1, compute, parse, encode) == (1.5, 2.5) and len(calls) == 3
    assert _store.read_record(path, "k", 1) == {"a": 1.5, "b": 2.5}  # rewritten
    assert _store.exact_float(0.25) == 0.25
    with pytest.raises(TypeError):
        _store.exact_float(1)  # an int is not a stored float
