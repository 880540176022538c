"""Config schema, YAML loader and the ``validate`` / ``config show`` commands."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml
from typer.testing import CliRunner

from wtftc import config
from wtftc.cli import app
from wtftc.errors import ConfigError
from wtftc.params import Scenario, Turbine
from wtftc.yamlio import loads_yaml

ROOT = Path(__file__).resolve().parents[1]
BAD = ROOT / "tests" / "bad_configs"
SHIPPED = sorted((ROOT / "configs").glob("*/*.yaml"))
runner = CliRunner()


def run(*args: str):
    res = runner.invoke(app, list(args))
    return res.exit_code, res.stdout, res.stderr


# fixture -> (line, dotted key, text that must appear in the message)
BAD_CASES = {
    "unknown_key_typo": (4, "drive_train.rotor_inertai", "did you mean 'rotor_inertia'"),
    "unknown_key_top": (4, "air_contnet", "did you mean 'air_content'"),
    "missing_fault_tolerance": (2, "fault_tolerance", "missing required key"),
    "missing_scenarios": (2, "scenarios", "missing required key"),
    "wrong_type_number": (4, "drive_train.rotor_inertia", "wrong type (got 'heavy'"),
    "wrong_type_list": (3, "controllers", "expected a list"),
    "negative_inertia": (4, "drive_train.rotor_inertia", "expected > 0"),
    "air_content_over_100": (6, "air_content.value_pct", "expected <= 100"),
    "air_content_negative": (6, "air_content.value_pct", "expected >= 0"),
    "air_content_outside_model": (6, "air_content.value_pct", "got 40; expected 7..15 %"),
    "wind_outside_cp": (8, "wind.mean.speeds[1]", "got 45 m/s; expected 3..40 m/s"),
    "lpv_wind_range_outside_cp": (6, "scheduling.wind_range_m_s[0]", "aerodynamic surface"),
    "unit_slip_pitch_rate": (4, "pitch.rate_limit_deg_s", "0.17 rad/s would be 9.74 deg/s"),
    "unit_slip_rpm": (4, "generator.rated_speed", "looks like rpm"),
    "unit_slip_fault_range": (7, "scheduling.fault_range", "looks like omega_n"),
    "unit_slip_air_fraction": (6, "air_content.value_pct", "looks like a fraction"),
    "unit_slip_efficiency_percent": (4, "generator.efficiency", "looks like percent"),
    "unit_slip_omega_3p_hz": (6, "weights.omega_3p", "looks like Hz"),
    "unknown_scenario_name": (6, "scenarios[1]", "did you mean 'fault15'? expected one of: "),
    # every shipped controller, in the loader's order (not a pinned copy that goes stale with each new config)
    "unknown_controller_name": (5, "controllers[1]", "expected one of: " + ", ".join(
        sorted(p.stem for p in (ROOT / "configs" / "controllers").glob("*.yaml")))),
    "unknown_turbine_name": (3, "turbine", "unknown turbine 'sloth2011'"),
    "unknown_controller_type": (3, "type", "expected one of: 'reference', 'lpv'"),
    "duplicate_key": (6, "rotor_inertia", "duplicate key (first at line 4"),
    "empty": (1, "", "empty file"),
    "comment_only": (1, "", "empty file"),
    "not_a_mapping_list": (1, "", "top level is a list"),
    "not_a_mapping_scalar": (1, "", "top level is a string"),
    "syntax_error": (4, "", "YAML syntax error"),
    "syntax_error_tab": (4, "", "not tabs"),
    "normalize_not_in_study": (5, "normalize.controller", "not in this study's controllers"),
    "ramp_backwards": (4, "air_content", "t2_s must exceed t1_s"),
    "not_finite": (4, "drive_train.torsion_stiffness", "not a finite number"),
    "invalid_choice": (6, "runtime.discretization", "expected 'tustin' or 'zoh'"),
    "step_after_end": (8, "air_content.t_s", "after the end of the run"),
    "ipm_unknown_option": (7, "solver.options", "'tol_fes' not an option of solver ipm; expected one of: max_iter"),
}


def test_every_bad_fixture_has_a_case():
    assert {p.stem for p in BAD.glob("*.yaml")} == set(BAD_CASES) | {"many_problems"}
    assert len(BAD_CASES) >= 15


@pytest.mark.parametrize("name", sorted(BAD_CASES))
def test_bad_config_gives_one_line_error_exit_2(name):
    line, key, text = BAD_CASES[name]
    path = str(BAD / f"{name}.yaml")
    code, out, err = run("validate", path)
    assert code == 2, (out, err)
    assert "Traceback" not in out + err
    lines = [ln for ln in err.splitlines() if ln.startswith(path)]
    assert lines, err
    prefix = f"{path}:{line}: {key}: " if key else f"{path}:{line}: "
    hits = [ln for ln in lines if ln.startswith(prefix)]
    assert hits, f"no line starts with {prefix!r}:\n{err}"
    assert any(text in ln for ln in hits), err


def test_all_problems_are_reported_at_once():
    code, _, err = run("validate", str(BAD / "many_problems.yaml"))
    assert code == 2
    assert ":4: drive_train.rotor_inertia: out of range" in err
    assert ":5: drive_train.gear_ratoi: unknown key (did you mean 'gear_ratio'" in err
    assert ":7: pitch.rate_limit_deg_s: wrong type" in err
    assert "3 configuration problems" in err


def test_validate_reports_every_file_and_fails_if_any_is_bad():
    code, out, err = run("validate", str(SHIPPED[0]), str(BAD / "negative_inertia.yaml"), str(BAD / "empty.yaml"))
    assert code == 2
    assert ": ok (" in out
    assert "negative_inertia.yaml:4:" in err and "empty.yaml:1:" in err


def test_missing_file_is_a_config_error_without_traceback(tmp_path):
    missing = str(tmp_path / "nope.yaml")
    code, out, err = run("validate", missing)
    assert code == 2
    assert f"{missing}: file not found" in err
    assert "Traceback" not in out + err


def test_folder_instead_of_file(tmp_path):
    code, _, err = run("validate", str(tmp_path))
    assert code == 2 and "is a folder" in err


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: f"{p.parent.name}/{p.name}")
def test_every_shipped_config_validates(path):
    code, out, err = run("validate", str(path))
    assert code == 0, err
    assert "ok (" in out


def test_validate_all_shipped_at_once():
    code, out, _ = run("validate", *map(str, SHIPPED))
    assert code == 0
    assert out.count(": ok (") == len(SHIPPED)


def test_config_show_fault15_prints_resolved_yaml_with_defaults():
    code, out, err = run("config", "show", "fault15")
    assert code == 0, err
    data = yaml.safe_load(out)
    s = Scenario.model_validate(data)  # round trip: the printout is a valid scenario
    assert s.air_content.value_pct == 15.0
    assert data["wind"]["length_scale"] == 600.0
    assert data["air_content_per_blade"] is None  # defaults are filled in


@pytest.mark.parametrize("name", ["sloth2010", "odgaard2009", "aftc", "pftc", "reference", "table1", "incipient"])
def test_config_show_every_kind(name):
    code, out, err = run("config", "show", name)
    assert code == 0, err
    assert yaml.safe_load(out)["name"] == name


def test_config_show_unknown_name_lists_valid_ones():
    code, out, err = run("config", "show", "fault16")
    assert code == 2
    assert "did you mean 'fault15'" in err and "nominal7" in err
    assert "Traceback" not in out + err


# --------------------------------------------------------------------------- library API


def test_paper_turbine_matches_sec_2f():
    t = config.load_turbine("sloth2010")
    assert t == Turbine()  # the preset and the params defaults are one set of values
    assert t.drive_train.rotor_inertia == 55e6
    assert t.drive_train.torsion_stiffness == 2.7e9
    assert t.pitch.natural_frequency_high_air == 5.73
    assert t.generator.rated_speed == 162.0 and t.generator.rated_power == 4.8e6


def test_benchmark_turbine_overrides_only_friction():
    t = config.load_turbine("odgaard2009")
    d = t.drive_train
    assert (d.torsion_damping, d.rotor_friction, d.generator_friction, d.efficiency) == (775.49, 7.11, 45.6, 0.97)
    base = config.load_turbine("sloth2010")
    assert t.pitch == base.pitch and t.generator == base.generator
    assert d.rotor_inertia == base.drive_train.rotor_inertia


def test_scenarios_air_content_and_alpha():
    pitch = config.load_turbine("sloth2010").pitch
    expect = {"nominal7": 0.0, "air09": 0.25, "air11": 0.5, "air13": 0.75, "fault15": 1.0}
    for name, alpha in expect.items():
        s = config.load_scenario(name)
        assert s.air_content.alpha(100.0, pitch) == pytest.approx(alpha)
        assert s.wind.mean.kind == "piecewise_linear"
        assert min(s.wind.mean.speeds) == 18.0 and max(s.wind.mean.speeds) == 25.0
        assert s.wind.turbulence_intensity == 0.12
    inc = config.load_scenario("incipient")
    assert inc.air_content.alpha(0.0, pitch) == 0.0
    assert inc.air_content.alpha(2500.0, pitch) == pytest.approx(0.5)
    assert inc.air_content.alpha(5000.0, pitch) == 1.0


def test_controllers_resolve_to_the_union():
    ref = config.load_controller("reference")
    assert isinstance(ref, config.ReferenceControllerConfig) and ref.kp == 4.0
    aftc = config.load_controller("aftc")
    pftc = config.load_controller("pftc")
    assert isinstance(aftc, config.LPVControllerConfig)
    assert (aftc.fault_tolerance, pftc.fault_tolerance) == ("active", "passive")
    lo, hi = aftc.scheduling.fault_range
    assert lo == pytest.approx(5.73**2, rel=1e-6) and hi == pytest.approx(11.11**2, rel=1e-6)
    assert aftc.scheduling.wind_range_m_s == (18.0, 25.0)
    assert aftc.lyapunov.X == "constant" and aftc.lyapunov.Y == "affine"


def test_table1_study_is_resolved():
    st = config.load_study("table1")
    assert list(st.controllers) == ["aftc", "pftc", "pftc_gf3", "aftc_rigid", "pftc_rigid", "reference",
                                    "benchmark_pi"]  # issues 11, 12, 14
    assert list(st.scenarios) == ["nominal7", "fault15"]
    assert isinstance(st.turbine, Turbine)
    assert st.duration == 5000.0 and all(s.duration == 5000.0 for s in st.scenarios.values())
    assert (st.normalize.controller, st.normalize.scenario) == ("aftc", "nominal7")
    assert (st.secondary_normalize.controller, st.secondary_normalize.scenario) == ("aftc", "fault15")
    assert st.seeds == 1 and st.root_seed == 2010


def test_study_duration_overrides_scenarios_and_turbine_overrides(tmp_path):
    p = tmp_path / "short.yaml"
    p.write_text(
        "name: short\nturbine: {preset: odgaard2009, pitch: {delay: 0.02}}\n"
        "controllers: [reference]\nscenarios: [nominal7]\nduration: 60\n"
        "normalize: {controller: reference, scenario: nominal7}\nsecondary_normalize: null\n"
    )
    st = config.load_study(p)
    assert st.scenarios["nominal7"].duration == 60.0
    assert st.turbine.pitch.delay == 0.02 and st.turbine.drive_train.rotor_friction == 7.11


def test_study_duration_before_a_scheduled_fault_is_an_error(tmp_path):
    p = tmp_path / "early.yaml"
    p.write_text(
        "name: early\ncontrollers: [aftc]\nscenarios: [nominal7, incipient]\nduration: 100\n"
        "secondary_normalize: null\n"
    )
    with pytest.raises(ConfigError) as exc:
        config.load_study(p)
    assert any(":4: duration: ends before scenario 'incipient'" in ln for ln in exc.value.problems)


def test_problems_inside_a_referenced_file_name_that_file(tmp_path):
    (tmp_path / "scenarios").mkdir()
    (tmp_path / "studies").mkdir()
    (tmp_path / "scenarios" / "windy.yaml").write_text("name: windy\nduration: 10\nwind:\n  turbulence: 0.1\n")
    (tmp_path / "studies" / "s.yaml").write_text("controllers: [aftc]\nscenarios: [windy]\nsecondary_normalize: null\n"
                                                 "normalize: {controller: aftc, scenario: windy}\n")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("WTFTC_CONFIG_DIR", str(tmp_path))
        with pytest.raises(ConfigError) as exc:
            config.load_study("s")
    assert any(ln.startswith(f"{tmp_path}/scenarios/windy.yaml:4: wind.turbulence: unknown key") for ln in exc.value.problems)


def test_config_dir_env_var_takes_precedence(tmp_path, monkeypatch):
    (tmp_path / "scenarios").mkdir()
    (tmp_path / "scenarios" / "fault15.yaml").write_text("preset: fault15\nduration: 42\n")
    monkeypatch.setenv("WTFTC_CONFIG_DIR", str(tmp_path))
    s = config.load_scenario("fault15")
    assert s.duration == 42.0 and s.air_content.value_pct == 15.0


def test_circular_preset_is_reported(tmp_path, monkeypatch):
    (tmp_path / "turbine").mkdir()
    (tmp_path / "turbine" / "a.yaml").write_text("preset: b\n")
    (tmp_path / "turbine" / "b.yaml").write_text("preset: a\n")
    monkeypatch.setenv("WTFTC_CONFIG_DIR", str(tmp_path))
    with pytest.raises(ConfigError, match="circular preset chain"):
        config.load_turbine("a")


def test_unknown_name_from_the_api_lists_valid_names():
    with pytest.raises(ConfigError) as exc:
        config.load_scenario("fault16")
    (line,) = exc.value.problems
    assert "unknown scenario 'fault16'" in line and "nominal7" in line


# --------------------------------------------------------------------------- YAML loader


@pytest.mark.parametrize("text,value", [("2.7e9", 2.7e9), ("1e-3", 1e-3), ("5E6", 5e6), ("-3e2", -300.0),
                                        (".5", 0.5), ("1.5", 1.5), ("12", 12), ("1_000", 1000)])
def test_yaml_numbers_are_read_as_numbers(text, value):
    v = loads_yaml(f"x: {text}\n")["x"]
    assert v == value and type(v) is type(value)


def test_yaml_quoted_number_stays_a_string():
    assert loads_yaml("x: '1e3'\n")["x"] == "1e3"


def test_yaml_duplicate_keys_all_reported():
    with pytest.raises(ConfigError) as exc:
        loads_yaml("a: 1\nb:\n  c: 1\n  c: 2\na: 3\n", source="f.yaml")
    assert sorted(exc.value.problems) == sorted(
        ["f.yaml:4: c: duplicate key (first at line 3; expected each key once)",
         "f.yaml:5: a: duplicate key (first at line 1; expected each key once)"]
    )


def test_yaml_non_string_key_rejected():
    with pytest.raises(ConfigError, match="key is not a string"):
        loads_yaml("on: 1\n")


def test_schema_rows_cover_every_leaf_and_docs_mention_them():
    doc = (ROOT / "docs" / "config.md").read_text()
    models = [Turbine, Scenario, config.ReferenceControllerConfig, config.LPVControllerConfig,
              config.RoscoControllerConfig, config.StudySpec]
    missing = [key for m in models for key, *_ in config.schema_rows(m) if f"`{key}`" not in doc]
    assert not missing, f"docs/config.md lacks: {missing}"


def test_docs_config_tables_match_the_schema_row_by_row():
    """Each table row of docs/config.md is the generated one: type, default, bounds, description."""
    doc = set((ROOT / "docs" / "config.md").read_text().splitlines())
    models = [Turbine, Scenario, config.ReferenceControllerConfig, config.LPVControllerConfig,
              config.RoscoControllerConfig, config.StudySpec]
    stale = [row for m in models for row in config.schema_markdown(m).splitlines() if row not in doc]
    assert not stale, "docs/config.md differs from the schema; expected these rows:\n" + "\n".join(stale)


def test_removed_key_names_the_reason_not_a_look_alike(tmp_path):
    """weights.noise_T_g was validated but never read (T_g is not in y): now an unknown key with the reason."""
    path = tmp_path / "old_aftc.yaml"
    path.write_text((ROOT / "configs" / "controllers" / "aftc.yaml").read_text().replace(
        "weights:", "weights:\n  noise_T_g: 90.0", 1))
    code, out, err = run("validate", str(path))
    assert code == 2 and "Traceback" not in out + err
    assert f"{path}:6: weights.noise_T_g: unknown key (removed: T_g is constant at full load" in err
    assert "did you mean" not in err


def test_passive_controller_with_a_fault_rate_is_rejected(tmp_path):
    path = tmp_path / "pftc_rate.yaml"
    path.write_text((ROOT / "configs" / "controllers" / "pftc.yaml").read_text().replace(
        "fault_rate: [0.0, 0.0]", "fault_rate: [-1.0, 1.0]"))
    code, _, err = run("validate", str(path))
    assert code == 2
    assert "scheduling.fault_rate: the PFTC's fault is an unmeasured, frozen parameter" in err


def test_digest_changes_with_any_setting():
    a = config.load_controller("aftc")
    b = a.model_copy(update={"weights": a.weights.model_copy(update={"k_S": 0.2})})
    assert config.digest(a) == config.digest(config.load_controller("aftc"))
    assert config.digest(a) != config.digest(b)
