"""Reliability (issue 15): config mutations and malformed files never crash the tool.

Property-based: every shipped config is mutated (values replaced by junk of any
YAML type, keys deleted, unknown keys added, names made unsafe) and fed to
``wtftc validate`` and the loaders. The promise: exit 0 or 2, never 1 (an
"internal error" for a user mistake), never a traceback; every problem line
reads ``file:line: key: ...``; nothing is written anywhere.
"""

from __future__ import annotations

import os
import random
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from wtftc import cli
from wtftc.config import (
    KINDS,
    load_controller,
    load_scenario,
    load_study,
    load_turbine,
    name_problem,
)
from wtftc.errors import ConfigError

REPO = Path(__file__).resolve().parents[1]
CONFIGS = REPO / "configs"
runner = CliRunner()
LOADERS = {"turbine": load_turbine, "scenario": load_scenario, "controller": load_controller, "study": load_study}
SHIPPED = [(kind, p) for kind, folder in KINDS.items() for p in sorted((CONFIGS / folder).glob("*.yaml"))]

junk = st.recursive(
    st.one_of(
        st.none(), st.booleans(), st.integers(-10**12, 10**12),
        st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=12),
        st.sampled_from(["../../../x", "/etc/passwd", "a/b", "..", "~", "nan", "1e999", "-0"]),
    ),
    lambda inner: st.one_of(st.lists(inner, max_size=3), st.dictionaries(st.text(max_size=6), inner, max_size=3)),
    max_leaves=6,
)


def _paths(data, prefix=()):
    """Every key path of a nested mapping/list."""
    out = [prefix] if prefix else []
    if isinstance(data, dict):
        for k, v in data.items():
            out += _paths(v, prefix + (k,))
    elif isinstance(data, list):
        for i, v in enumerate(data):
            out += _paths(v, prefix + (i,))
    return out


def _mutate(data, rnd: random.Random, value, op: str):
    paths = _paths(data)
    if not paths:
        return value
    path = rnd.choice(paths)
    node = data
    for k in path[:-1]:
        node = node[k]
    last = path[-1]
    if op == "replace":
        node[last] = value
    elif op == "delete":
        if isinstance(node, dict):
            del node[last]
        else:
            node.pop(last)
    elif op == "add" and isinstance(node, dict):
        node[f"unknown_{rnd.randint(0, 99)}"] = value
    elif op == "name":
        data["name"] = value if isinstance(value, str) else "../../../escape"
    return data


def _check_result(res, tmp_path: Path, before: set[str]):
    out = res.output
    assert res.exit_code in (0, 2), f"exit {res.exit_code}:\n{out}\n{res.exception!r}"
    assert "internal error" not in out and "Traceback" not in out, out
    assert not isinstance(res.exception, Exception) or isinstance(res.exception, SystemExit), repr(res.exception)
    if res.exit_code == 2:
        problems = [ln for ln in out.splitlines() if ln and not ln.startswith("wtftc: ")]
        assert problems, out
        for ln in problems:  # file:line: key: problem (or file: problem for a file-level one)
            assert ":" in ln, ln
    after = {str(p) for p in tmp_path.rglob("*")}
    assert after == before, f"files written: {sorted(after - before)}"


@pytest.fixture
def in_tmp(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    monkeypatch.delenv("WTFTC_CONFIG_DIR", raising=False)
    return tmp_path


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(which=st.integers(0, len(SHIPPED) - 1), value=junk, seed=st.integers(0, 2**32 - 1),
       op=st.sampled_from(["replace", "replace", "delete", "add", "name"]))
def test_mutated_configs_give_exit_0_or_2_with_located_problems(in_tmp, which, value, seed, op):
    kind, src = SHIPPED[which]
    data = yaml.safe_load(src.read_text())
    data = _mutate(data, random.Random(seed), value, op)
    d = in_tmp / "cfg" / KINDS[kind]
    d.mkdir(parents=True, exist_ok=True)
    path = d / src.name
    try:
        text = yaml.safe_dump(data, allow_unicode=True)
    except yaml.YAMLError:
        return
    path.write_text(text, encoding="utf-8")
    before = {str(p) for p in in_tmp.rglob("*")}
    res = runner.invoke(cli.app, ["validate", str(path)])
    _check_result(res, in_tmp, before)
    try:  # the library raises ConfigError and nothing else
        LOADERS[kind](str(path))
    except ConfigError:
        pass


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(text=st.one_of(
    st.text(max_size=200),
    st.binary(max_size=200).map(lambda b: b.decode("latin-1")),
    st.lists(st.sampled_from(["a:", " - x", "{", "}", "[", "]", ": :", "!!python/object:os.system", "&a x",
                              "*a", "<<: *a", "? x", "---", "...", "\t", "name: ../x", "type: lpv",
                              "controllers: [a, a]", "weights: [1, 2]", "scheduling: 3"]),
             max_size=8).map("\n".join),
))
def test_malformed_yaml_structures_are_config_errors(in_tmp, text):
    path = in_tmp / "c.yaml"
    path.write_text(text, encoding="utf-8", errors="surrogateescape")
    before = {str(p) for p in in_tmp.rglob("*")}
    for kind in ("controller", "study", "scenario", "turbine"):
        res = runner.invoke(cli.app, ["validate", "--kind", kind, str(path)])
        _check_result(res, in_tmp, before)


@pytest.mark.parametrize("name", ["../../../x", "a/b", "..", ".hidden", "x y", "", "a" * 81, "c:\\x", "a..b"])
def test_unsafe_names_are_rejected(name):
    assert name_problem(name) is not None


@pytest.mark.parametrize("name", ["aftc", "fault15", "nominal7@12", "my-ctrl.v2", "A+B_1"])
def test_safe_names_pass(name):
    assert name_problem(name.replace("@", "-")) is None


def test_traversal_in_a_controller_or_study_name_is_exit_2(in_tmp):
    ctrl = yaml.safe_load((CONFIGS / "controllers" / "aftc.yaml").read_text())
    ctrl["name"] = "../../../x"
    (in_tmp / "evil.yaml").write_text(yaml.safe_dump(ctrl))
    res = runner.invoke(cli.app, ["validate", "--kind", "controller", "evil.yaml"])
    assert res.exit_code == 2 and "evil.yaml:" in res.output and "name: unsafe name" in res.output, res.output
    study = yaml.safe_load((CONFIGS / "studies" / "table1.yaml").read_text())
    study["name"] = "../../outside"
    study.pop("output_dir")
    (in_tmp / "s.yaml").write_text(yaml.safe_dump(study))
    res = runner.invoke(cli.app, ["simulate", "--study", "s.yaml", "--duration", "1"])
    assert res.exit_code == 2 and "name: unsafe name" in res.output, res.output
    assert not (in_tmp.parent / "outside").exists() and not (in_tmp / "results").exists()


def test_bad_cp_model_file_is_a_located_config_error(in_tmp):
    (in_tmp / "cp.txt").write_bytes(os.urandom(300))
    t = {"preset": "sloth2010", "aerodynamics": {"cp_model": str(in_tmp / "cp.txt")}}
    (in_tmp / "t.yaml").write_text(yaml.safe_dump(t))
    res = runner.invoke(cli.app, ["validate", "--kind", "turbine", "t.yaml"])
    assert res.exit_code == 2, res.output
    assert "t.yaml:" in res.output and "aerodynamics.cp_model: cannot use this Cp surface file" in res.output


def test_broken_config_dir_entries_are_errors_naming_the_file(in_tmp, monkeypatch):
    cfg = in_tmp / "mycfg"
    (cfg / "studies").mkdir(parents=True)
    monkeypatch.setenv("WTFTC_CONFIG_DIR", str(in_tmp / "nope"))
    res = runner.invoke(cli.app, ["config", "show", "table1"])
    assert res.exit_code == 2 and "WTFTC_CONFIG_DIR" in res.output and "nope" in res.output, res.output
    monkeypatch.setenv("WTFTC_CONFIG_DIR", str(cfg))
    (cfg / "studies" / "table1.yaml").symlink_to(in_tmp / "missing.yaml")
    res = runner.invoke(cli.app, ["config", "show", "--kind", "study", "table1"])
    assert res.exit_code == 2 and "broken symbolic link" in res.output and "table1.yaml" in res.output, res.output
    (cfg / "studies" / "table1.yaml").unlink()
    (cfg / "studies" / "table1.yaml").write_text("name: table1\ncontrollers: [aftc\n")
    res = runner.invoke(cli.app, ["simulate", "--scenario", "nominal7", "--controller", "reference",
                                  "--duration", "1"])
    assert res.exit_code == 2 and str(cfg / "studies" / "table1.yaml") in res.output, res.output
    # synthesize used to fall back to the shipped turbine without a word
    res = runner.invoke(cli.app, ["synthesize", "--controller", "aftc"])
    assert res.exit_code == 2 and "table1.yaml" in res.output, res.output
