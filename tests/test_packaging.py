"""Packaging: every import is declared, the configs ship in the wheel, the search path finds them.

The full check (build the wheel, install it without extras in a fresh venv,
run it outside the checkout) is ``tools/wheel_smoke.sh``, run by ``.ci/run``.
"""

from __future__ import annotations

import ast
import re
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())

# import name -> distribution name, where they differ
_DIST = {"yaml": "pyyaml", "control": "control", "sklearn": "scikit-learn"}
# imported only inside try/except ImportError (optional at run time)
_OPTIONAL_OK = {"threadpoolctl"}


def _requirement_names(reqs: list[str]) -> set[str]:
    return {re.split(r"[<>=!~\[; ]", r, maxsplit=1)[0].strip().lower() for r in reqs}


def _third_party_imports(pkg: Path) -> dict[str, set[str]]:
    """Top-level module -> files importing it (module level or lazily in a function)."""
    std = set(sys.stdlib_module_names)
    out: dict[str, set[str]] = {}
    for path in pkg.rglob("*.py"):
        tree = ast.parse(path.read_text(), str(path))
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            else:
                continue
            for n in names:
                top = n.split(".")[0]
                if top not in std and top != "wtftc":
                    out.setdefault(top, set()).add(str(path.relative_to(ROOT)))
    return out


def test_every_third_party_import_is_a_declared_dependency():
    deps = _requirement_names(PYPROJECT["project"]["dependencies"])
    extras = {k: _requirement_names(v) for k, v in PYPROJECT["project"]["optional-dependencies"].items()}
    optional_mods = {"distributed": "dask", "dask": "dask", "xarray": "xarray"}
    missing = []
    for mod, files in sorted(_third_party_imports(ROOT / "wtftc").items()):
        dist = _DIST.get(mod, mod).lower()
        if dist in deps or mod in _OPTIONAL_OK:
            continue
        extra = optional_mods.get(mod)
        if extra is not None and dist in extras.get(extra, set()):
            continue
        missing.append(f"{mod} (imported by {', '.join(sorted(files))})")
    assert not missing, "undeclared dependencies: " + "; ".join(missing)


def test_the_import_scan_sees_the_cli_framework():
    # guards the test above against scanning nothing: cli.py imports typer (which bundles its own
    # click since 0.29; cli.py only looks click up when it is installed, in _passthrough)
    imports = _third_party_imports(ROOT / "wtftc")
    assert "wtftc/cli.py" in imports["typer"]
    assert "typer" in _requirement_names(PYPROJECT["project"]["dependencies"])


def test_every_config_folder_ships_as_a_package():
    st = PYPROJECT["tool"]["setuptools"]
    assert st["package-dir"]["wtftc.configs"] == "configs"
    folders = sorted(p.name for p in (ROOT / "configs").iterdir() if p.is_dir())
    assert folders, "no config folders found"
    missing = [f for f in folders if f"wtftc.configs.{f}" not in st["packages"]]
    assert not missing, f"configs/{missing} would not ship in the wheel: add wtftc.configs.<folder> to packages"
    assert st["package-data"]["wtftc.configs"] == ["*/*.yaml"]


def test_license_is_an_spdx_expression():
    # a TOML table here makes setuptools >= 77 warn (and is deprecated)
    assert PYPROJECT["project"]["license"] == "BSD-3-Clause"


def test_shipped_configs_inside_the_package_win_outside_a_checkout(monkeypatch, tmp_path):
    import shutil

    import wtftc.config as config

    # an installed wheel: the package holds wtftc/configs; a stray site-packages/configs
    # (any other distribution may install one) must not shadow it
    pkg = tmp_path / "site-packages" / "wtftc" / "configs"
    shutil.copytree(ROOT / "configs", pkg)
    stray = tmp_path / "site-packages" / "configs" / "scenarios"
    stray.mkdir(parents=True)
    (stray / "stray.yaml").write_text("duration: 1.0\n")
    monkeypatch.setattr(config, "_PKG_CONFIGS", pkg)
    monkeypatch.setattr(config, "_REPO_CONFIGS", stray.parent)
    monkeypatch.chdir(tmp_path)
    monkeypatch.delenv("WTFTC_CONFIG_DIR", raising=False)
    assert config.shipped_configs() == pkg
    assert "fault15" in config.available("scenario") and "stray" not in config.available("scenario")
    assert config.load_study("table1").name == "table1"


def test_shipped_configs_in_a_checkout_are_the_top_level_folder():
    import wtftc.config as config

    assert not config._PKG_CONFIGS.exists()  # the checkout has no wtftc/configs (team layout)
    assert config.shipped_configs() == ROOT / "configs"


def test_validate_accepts_config_names_and_rejects_unknown_ones(tmp_path, monkeypatch):
    from wtftc.config import validate_files

    monkeypatch.chdir(tmp_path)
    ok, bad = validate_files(["fault15", "nominal8"])
    assert ok.problems == [] and ok.kind == "scenario" and ok.path.endswith("scenarios/fault15.yaml")
    assert len(bad.problems) == 1 and "not a config name" in bad.problems[0] and "nominal7" in bad.problems[0]


@pytest.mark.parametrize("target", ["wheel-smoke"])
def test_ci_runs_the_wheel_smoke_test(target):
    assert "tools/wheel_smoke.sh" in (ROOT / ".ci" / "run").read_text()
    assert f"{target}:" in (ROOT / "Makefile").read_text()
