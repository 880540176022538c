"""`wtftc synthesize --controller`: names, comma lists, aliases and 'all'."""

from __future__ import annotations

import pytest
from typer.testing import CliRunner

from wtftc.cli import app
from wtftc.commands import synthesis_names
from wtftc.errors import ConfigError


def test_all_is_every_lpv_config_that_owns_its_synthesis():
    names = synthesis_names("all")
    assert "aftc" in names and "pftc" in names
    assert "aftc_oracle" not in names  # synthesis_of: aftc shares aftc's entry
    assert "reference" not in names


def test_an_alias_stands_for_its_target_and_duplicates_collapse():
    assert synthesis_names("aftc_oracle, aftc,pftc") == ["aftc", "pftc"]


@pytest.mark.parametrize("spec, expected", [("reference", "not an LPV controller"),
                                            ("aftcc", "did you mean 'aftc'"),
                                            (" , ", "give controller names")])
def test_bad_names_are_config_errors(spec, expected):
    with pytest.raises(ConfigError) as exc:
        synthesis_names(spec)
    assert expected in str(exc.value.problems)


def test_cli_reports_a_bad_name_on_one_line_with_exit_2():
    r = CliRunner().invoke(app, ["synthesize", "--controller", "reference"])
    assert r.exit_code == 2
    assert "Traceback" not in r.output
