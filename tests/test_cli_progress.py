"""CLI: progress for long waits, -q/-v, shell completion, units in --help."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from types import SimpleNamespace

import pytest
from typer.testing import CliRunner

from wtftc import cli


def _wtftc(*args, cwd):
    env = dict(os.environ, MPLBACKEND="Agg")
    return subprocess.run([sys.executable, "-m", "wtftc.cli", *args], cwd=cwd, capture_output=True, text=True,
                          env=env, timeout=600)


@pytest.fixture(autouse=True)
def _normal_verbosity():
    cli._VERBOSITY[0] = 0
    yield
    cli._VERBOSITY[0] = 0


def test_units_in_brackets_survive_rich_help():
    r = CliRunner().invoke(cli.app, ["simulate", "--help"], env={"COLUMNS": "200"})
    assert r.exit_code == 0 and "Simulated time [s]" in r.output
    r = CliRunner().invoke(cli.app, ["plot", "--help"], env={"COLUMNS": "200"})
    assert r.exit_code == 0 and "[m/s]" in r.output and "margins" in r.output


def test_global_options_and_completion():
    r = CliRunner().invoke(cli.app, ["--help"], env={"COLUMNS": "200"})
    for opt in ("--quiet", "-q", "--verbose", "-v", "--install-completion", "--show-completion"):
        assert opt in r.output, opt
    r = CliRunner().invoke(cli.app, ["-q", "-v", "config", "list"])
    assert r.exit_code == 2 and "at most one" in r.output


def test_waiting_prints_heartbeats_off_a_terminal(capsys):
    with cli._Waiting("solving", every=0.05):
        time.sleep(0.3)
    err = capsys.readouterr().err.splitlines()
    assert err[0] == "wtftc: solving"
    beats = [x for x in err if x.startswith("wtftc: ... still solving (")]
    assert len(beats) >= 3
    time.sleep(0.15)  # stopped on exit: no more lines
    assert capsys.readouterr().err == ""
    cli._VERBOSITY[0] = -1
    with cli._Waiting("solving", every=0.05):
        time.sleep(0.15)
    assert capsys.readouterr().err == ""


def test_sweep_view_says_what_it_waits_for_until_the_first_case(capsys):
    view = cli._SweepProgressView(2, jobs=2)
    with view:
        first = capsys.readouterr().err
        assert "loading the compiled kernels" in first
        view.update(SimpleNamespace(case_id="a", status="ok", done=1, total=2, failed=0, diverged=0,
                                    skipped=0, elapsed=1.0, eta=1.0, message=None))
        assert view._first is None  # the heartbeat stopped with the first case
        assert "[1/2] a: ok" in capsys.readouterr().err


def test_quiet_simulate_prints_only_the_results(tmp_path):
    r = _wtftc("-q", "simulate", "--scenario", "nominal7", "--controller", "reference", "--duration", "2",
               "-j", "1", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "wtftc:" not in r.stderr and "[1/1]" not in r.stderr
    assert "nominal7-2s__reference__s000" in r.stdout  # a non-default duration is part of the case id
    r = _wtftc("simulate", "--scenario", "nominal7", "--controller", "reference", "--duration", "2",
               "-j", "1", "--out", "again", cwd=tmp_path)
    # progress lines (a wait line such as "wtftc: planning" appears only for waits over 2 s off a terminal)
    assert "[1/1] nominal7-2s__reference__s000" in r.stderr
