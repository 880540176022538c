"""The command line: every command is registered, errors never show a traceback."""

from __future__ import annotations

import subprocess
import sys

import pytest
import typer
from typer.testing import CliRunner

from wtftc import cli
from wtftc.errors import ConfigError

runner = CliRunner()
COMMANDS = ["validate", "config", "synthesize", "simulate", "verify", "tune", "table", "plot", "bracket"]


def test_help_lists_every_command():
    res = runner.invoke(cli.app, ["--help"])
    assert res.exit_code == 0
    for name in COMMANDS:
        assert name in res.stdout


@pytest.mark.parametrize("args", [[c, "--help"] for c in COMMANDS] + [["config", "show", "--help"]])
def test_every_command_has_help(args):
    res = runner.invoke(cli.app, args)
    assert res.exit_code == 0, res.output
    assert "Usage" in res.stdout


def test_console_script_runs_in_a_fresh_process():
    res = subprocess.run([sys.executable, "-m", "wtftc.cli", "--version"], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0 and res.stdout.startswith("wtftc ")


def test_unknown_plot_kind_lists_valid_ones():
    res = runner.invoke(cli.app, ["plot", "bogus"])
    assert res.exit_code == 2
    assert "expected one of cp, fig5" in res.stderr


def _invoke(exc: BaseException):
    """Run a throwaway command that raises ``exc`` through the error handler."""
    app = typer.Typer()

    @app.command()
    @cli._handled
    def boom() -> None:
        raise exc

    @app.command()
    def other() -> None:  # a second command keeps typer in multi-command mode
        pass

    return runner.invoke(app, ["boom"])


@pytest.mark.parametrize(
    "exc,code,text",
    [
        (ConfigError(["f.yaml:3: a.b: bad (got 1; expected 2)"]), 2, "f.yaml:3: a.b: bad (got 1; expected 2)"),
        (FileNotFoundError(2, "No such file", "results/x.h5"), 2, "file not found: results/x.h5"),
        (ModuleNotFoundError("No module named 'wtftc.lpv.verify'", name="wtftc.lpv.verify"), 1,
         "internal error: ModuleNotFoundError"),  # a broken install is a bug, not a feature to come
        (ModuleNotFoundError("No module named 'dask'", name="dask"), 1, "missing dependency 'dask'"),
        (RuntimeError("kaboom"), 1, "internal error: RuntimeError: kaboom"),
    ],
)
def test_error_handler_prints_one_line_no_traceback(exc, code, text, monkeypatch):
    monkeypatch.delenv("WTFTC_DEBUG", raising=False)
    res = _invoke(exc)
    assert res.exit_code == code
    assert text in res.stderr
    assert "Traceback" not in res.output
    assert res.exception is None or isinstance(res.exception, SystemExit)


def test_debug_env_shows_the_real_exception(monkeypatch):
    monkeypatch.setenv("WTFTC_DEBUG", "1")
    res = _invoke(RuntimeError("kaboom"))
    assert isinstance(res.exception, RuntimeError)


def test_split_comma_lists():
    assert cli._split(["a,b", "c", " d , "]) == ["a", "b", "c", "d"]
    assert cli._split(None) is None


def test_verify_takes_a_controller_name(tmp_path, monkeypatch):
    """`wtftc verify NAME` resolves an LPV controller to its stable file; a PI or unknown name is exit 2."""
    from typer.testing import CliRunner

    import wtftc.cache
    import wtftc.commands as cs
    from wtftc.cli import app

    monkeypatch.chdir(tmp_path)
    r = CliRunner().invoke(app, ["verify", "reference"])
    assert r.exit_code == 2 and "not an LPV controller" in r.output
    r = CliRunner().invoke(app, ["verify", "nosuch"])
    assert r.exit_code == 2 and "unknown controller 'nosuch'" in r.output
    r = CliRunner().invoke(app, ["verify", "aftc_oracle"])  # an alias: its target's file, not there yet
    assert r.exit_code == 2 and "results/controllers/aftc.h5" in r.output and "wtftc synthesize" in r.output
    seen = []
    target = wtftc.cache.stable_path("aftc", tmp_path)
    target.parent.mkdir(parents=True)
    target.write_bytes(b"")
    monkeypatch.setattr(cs, "verify_lines", lambda file, **kw: (seen.append(file), (True, ["ok"]))[1])
    r = CliRunner().invoke(app, ["verify", "aftc_oracle", "--no-tightness"])
    assert r.exit_code == 0, r.output
    assert seen == [target]


@pytest.mark.parametrize(("args", "needle"), [
    (["bracket", "aftc"], "not a passive LPV controller"),
    (["bracket", "no_such_controller"], "no_such_controller"),
    (["bracket", "pftc", "--method", "newton"], "newton"),
    (["bracket", "pftc", "--method", "two_step", "--iterations", "2"], "needs method: alternating or sequential"),
])
def test_bracket_refuses_bad_input_with_exit_2(args, needle, tmp_path):
    res = runner.invoke(cli.app, [*args, "--out", str(tmp_path / "b")])
    assert res.exit_code == 2, res.output
    assert needle in res.output and "Traceback" not in res.output
    assert not (tmp_path / "b").exists()  # nothing written


def test_bracket_method_choices_are_the_settings_methods():
    """cli.PFTCMethod is a copy of LPVPassive.method's Literal (typer needs an enum at import): pinned."""
    import typing

    from wtftc.lpv.settings import LPVPassive

    assert {m.value for m in cli.PFTCMethod} == set(typing.get_args(LPVPassive.model_fields["method"].annotation))
