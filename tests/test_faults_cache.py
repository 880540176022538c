"""Reliability (issue 15 class 6, issue 16's keyed stable file): tamper tests on controller files.

One AFTC synthesis (~35 s) for the module. Then: every attribute that changes a
result is under ``content_sha256``; damaged or foreign files given to ``verify``
are exit 2 naming the file (never "internal error"); a damaged stable file is
repaired from a valid cache entry with a message; a controller for another
turbine goes to its own stable file and never replaces ``aftc.h5``; a
re-synthesis says why.
"""

from __future__ import annotations

import shutil
import warnings
from pathlib import Path
from unittest import mock

import h5py
import numpy as np
import pytest
import typer
from typer.testing import CliRunner

import wtftc.lpv.design as design_mod
from wtftc import cli
from wtftc.cache import ensure_controller, stable_path
from wtftc.config import default_turbine, load_controller, load_turbine
from wtftc.lpv.store import CacheError, CacheWarning, check_file

runner = CliRunner()


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    root = tmp_path_factory.mktemp("ctrl")
    # the checksum covers the file's attributes, whatever the model: the aftc config on the paper's rigid
    # model (9 states) solves in a third of the time of the shipped tower model
    cfg, tb = load_controller("aftc"), default_turbine()
    cfg = cfg.model_copy(update={"model": cfg.model.model_copy(update={"tower": "rigid"})})
    designs = []
    real = design_mod.design_controller

    def capture(*a, **k):
        designs.append(real(*a, **k))
        return designs[-1]

    with mock.patch.object(design_mod, "design_controller", capture), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = ensure_controller(cfg, tb, root=root)
    assert res.built and res.path == root / "results" / "controllers" / "aftc.h5"
    return cfg, tb, designs[0], root, res


def _copy(src: Path, dst: Path) -> Path:
    shutil.copy(src, dst)
    return dst


def _no_synthesis(*a, **k):
    pytest.fail("re-synthesised although a valid cache entry exists")


@pytest.mark.parametrize("where, attr, value", [
    ("trajectory", "omega_g_nom", 150.0),  # issue 15: 13000x the speed error, silently
    ("/", "gamma", 0.1),
    ("/", "lyapunov_Y", "constant"),
    ("scaling", "state_units", "[]"),
])
def test_every_attribute_is_under_the_checksum(built, tmp_path, where, attr, value):
    *_, res = built
    f = _copy(res.path, tmp_path / "aftc.h5")
    check_file(f)
    with h5py.File(f, "r+") as h:
        h[where].attrs[attr] = value
    with pytest.raises(CacheError, match="checksum mismatch"):
        check_file(f)
    r = runner.invoke(cli.app, ["verify", str(f)])
    assert r.exit_code == 2 and str(f) in r.output and "internal error" not in r.output, r.output


def test_datasets_are_under_the_checksum_too(built, tmp_path):
    *_, res = built
    f = _copy(res.path, tmp_path / "aftc.h5")
    with h5py.File(f, "r+") as h:
        h["solution"]["X0"][0, 0] += 1e-9
    with pytest.raises(CacheError, match="checksum mismatch"):
        check_file(f)


@pytest.mark.parametrize("kind", ["empty", "random", "foreign", "truncated", "folder", "yaml"])
def test_bad_files_given_to_verify_are_exit_2_naming_the_file(built, tmp_path, kind):
    *_, res = built
    f = tmp_path / "bad.h5"
    if kind == "empty":
        f.write_bytes(b"")
    elif kind == "random":
        f.write_bytes(np.random.default_rng(0).bytes(4096))
    elif kind == "foreign":
        with h5py.File(f, "w") as h:
            h["x"] = np.arange(3)
    elif kind == "truncated":
        f.write_bytes(res.path.read_bytes()[:5000])
    elif kind == "folder":
        f.mkdir()
    else:
        f = tmp_path / "aftc.yaml"
        f.write_text("name: aftc\n")
    r = runner.invoke(cli.app, ["verify", str(f)])
    assert r.exit_code == 2, r.output
    assert str(f) in r.output and "internal error" not in r.output and "Traceback" not in r.output, r.output


def test_a_damaged_stable_file_is_repaired_from_the_cache_entry(built, monkeypatch):
    cfg, tb, _, root, res = built
    good = res.entry.read_bytes()
    with h5py.File(res.path, "r+") as h:  # keeps its cache_key: used to pass as "up to date"
        h["trajectory"].attrs["omega_g_nom"] = 150.0
    monkeypatch.setattr(design_mod, "design_controller", _no_synthesis)
    with pytest.warns(CacheWarning, match="repaired .*aftc.h5 from the valid cache entry"):
        r2 = ensure_controller(cfg, tb, root=root)
    assert not r2.built and res.path.read_bytes() == good
    check_file(res.path, r2.key)
    # a truncated stable file too
    res.path.write_bytes(good[:3000])
    with pytest.warns(CacheWarning, match="repaired"):
        ensure_controller(cfg, tb, root=root)
    assert res.path.read_bytes() == good


def test_another_turbine_never_replaces_the_stable_file_and_says_why(built, monkeypatch):
    cfg, tb, design, root, res = built
    before = res.path.read_bytes()
    other = load_turbine("odgaard2009")
    monkeypatch.setattr(design_mod, "design_controller", lambda *a, **k: design)  # stands in for the solve
    with pytest.warns(CacheWarning, match="synthesising aftc for turbine 'odgaard2009'"):
        r = ensure_controller(cfg, other, root=root)
    assert r.built and r.path == stable_path("aftc", root, other) and r.path.name == "aftc@odgaard2009.h5"
    assert res.path.read_bytes() == before
    with h5py.File(r.path, "r") as h:
        assert h.attrs["turbine_tag"] == "odgaard2009"
    # a changed config for the same turbine replaces its file, and says why
    changed = cfg.model_copy(update={"weights": cfg.weights.model_copy(update={"k_M": 0.3})})
    with pytest.warns(CacheWarning, match="re-synthesising aftc: .*the controller config changed"):
        ensure_controller(changed, tb, root=root)
    shutil.copy(res.entry, res.path)  # restore for the other tests


@pytest.mark.parametrize("name", ["../../../x", "a/b", ".."])
def test_stable_path_never_leaves_its_folder(name):
    from wtftc.errors import ConfigError

    with pytest.raises(ConfigError, match="unsafe name"):
        stable_path(name, Path("."))


def test_a_failing_command_exit_is_passed_through_not_an_internal_error(capsys):
    @cli._handled
    def failing():
        raise typer.Exit(1)

    with pytest.raises(BaseException) as info:
        failing()
    assert type(info.value).__name__ == "Exit" and getattr(info.value, "exit_code", None) == 1
    assert "internal error" not in capsys.readouterr().err
    try:
        import click
    except ImportError:
        return

    @cli._handled
    def failing_click():
        raise click.exceptions.Exit(3)

    with pytest.raises(click.exceptions.Exit):
        failing_click()


def test_a_controller_is_read_once_per_process_until_its_file_changes(built, monkeypatch):
    """issue 17: planning builds each LPV controller once per scenario; its HDF5 is checked and read once
    while the stable file and the cache entry keep their identity, and again once one is replaced."""
    import os

    import wtftc.lpv.controller as lc
    import wtftc.sim.factory as factory
    from wtftc.config import load_scenario
    from wtftc.sim.factory import build_controller

    cfg, tb, _, root, res = built
    factory._LOADED.clear()
    reads = []
    real = lc.load_controller
    monkeypatch.setattr(lc, "load_controller", lambda p: reads.append(p) or real(p))
    a = build_controller(cfg, tb, load_scenario("nominal7"), root=root)
    b = build_controller(cfg, tb, load_scenario("nominal7"), root=root)
    assert len(reads) == 1
    assert np.array_equal(a.params, b.params) and a.params is not b.params
    tmp = res.path.with_name(".replaced.h5")
    shutil.copy(res.path, tmp)
    os.replace(tmp, res.path)  # the same bytes in another file: checked and read again
    c = build_controller(cfg, tb, load_scenario("nominal7"), root=root)
    assert len(reads) == 2 and np.array_equal(a.params, c.params)
    factory._LOADED.clear()
