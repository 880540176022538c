"""The two YAML loaders of :mod:`wtftc.yamlio` pinned together (issue 17: configs read by libyaml).

:func:`wtftc.yamlio.loads_yaml` reads with libyaml's parser first and falls back to the
pure-Python :class:`wtftc.yamlio.ConfigLoader` on anything but clean data, so that the
error messages are always the Python loader's. Both must give the same data, types and
line records for every shipped config.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from wtftc import yamlio

CONFIGS = sorted((Path(__file__).resolve().parent.parent / "configs").rglob("*.yaml"))


def _python(text, source):
    loader = yamlio.ConfigLoader(text, source=source)
    try:
        return loader.get_single_data()
    finally:
        loader.dispose()


def _records(d):
    """(type, line, origins) of every container, recursively, with the values."""
    if isinstance(d, yamlio.LineDict):
        return ("map", d.source, d.line, sorted(d.origins.items()), [(k, _records(v)) for k, v in d.items()])
    if isinstance(d, yamlio.LineList):
        return ("seq", d.source, d.line, list(d.origins), [_records(v) for v in d])
    return (type(d).__name__, d)


def test_the_shipped_configs_are_many():
    assert len(CONFIGS) > 30


@pytest.mark.skipif(yamlio._FastConfigLoader is None, reason="PyYAML without libyaml")
@pytest.mark.parametrize("path", CONFIGS, ids=lambda p: p.name)
def test_libyaml_and_python_loaders_give_the_same_data_and_lines(path):
    text = path.read_text(encoding="utf-8")
    fast = yamlio._FastConfigLoader(text, source=str(path))
    try:
        got = fast.get_single_data()
    finally:
        fast.dispose()
    assert not fast.problems
    assert _records(got) == _records(_python(text, str(path)))
    assert _records(yamlio.loads_yaml(text, str(path))) == _records(got)


def test_the_record_comparison_can_fail():
    a = yamlio.loads_yaml("x: 1\ny: [1, 2e3]\n")
    b = yamlio.loads_yaml("x: 1\n\ny: [1, 2e3]\n")  # y one line lower
    assert a == b and _records(a) != _records(b)


@pytest.mark.parametrize("text, expect", [
    ("a: 1\na: 2\n", "2: a: duplicate key (first at line 1"),
    ("a: [1,\n", "YAML syntax error"),
    ("a:\n\tb: 1\n", "tabs"),
    ("- 1\n", "top level is a list"),
])
def test_errors_are_the_python_loaders_messages(text, expect):
    with pytest.raises(yamlio.ConfigError) as exc:
        yamlio.loads_yaml(text, "f.yaml")
    assert expect in str(exc.value)
    with pytest.raises(yamlio.ConfigError) as py:  # the pure-Python loader alone gives the same message
        fast, yamlio._FastConfigLoader = yamlio._FastConfigLoader, None
        try:
            yamlio.loads_yaml(text, "f.yaml")
        finally:
            yamlio._FastConfigLoader = fast
    assert str(py.value) == str(exc.value)
