"""The diagnosis-error table (issue 7): AFTC, PFTC and PI under each diagnosis error.

Table I (:mod:`wtftc.report`) has one row per (air content, controller); the
diagnosis study has several scenarios at the same air content (``fault15``
and ``diag_bias`` are both 15 %), so it gets its own layout: one row per
scenario, one column pair (int e^2, int beta_dot^2) per controller, each the
mean over seeds divided by the mean of the normalising case (the AFTC at
``nominal7`` with a correct diagnosis, as in Table I). The last column says
which of AFTC and PFTC has the lower int e^2 under that scenario.

``wtftc table --study diagnosis`` writes ``diagnosis_table.md`` and
``diagnosis_table.csv`` into the study's results folder.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import pandas as pd

__all__ = ["DiagnosisTable", "build_diagnosis_table", "write_diagnosis_table", "describe_error", "diagnosis_labels"]

_METRICS = (("ise_omega_g", "int e^2"), ("ise_beta_dot", "int beta_dot^2"))


def describe_error(scenario) -> str:
    """Short label of a scenario's air content and diagnosis error, e.g. '15 %; bias +50 %'."""
    ac = scenario.air_content
    kind = getattr(ac, "kind", "constant")
    if kind == "constant":
        air = f"{ac.value_pct:g} %"
    elif kind == "step":
        air = f"{ac.before_pct:g} -> {ac.value_pct:g} % step at {ac.t_s:g} s"
    elif kind == "ramp":
        air = f"{ac.before_pct:g} -> {ac.value_pct:g} % ramp {ac.t1_s:g}-{ac.t2_s:g} s"
    else:
        air = str(kind)
    e = getattr(scenario, "diagnosis_error", None)
    if e is None or e.kind == "none":
        return f"{air}; correct diagnosis"
    if e.kind == "bias":
        parts = []
        if e.bias_fraction:
            parts.append(f"{100 * e.bias_fraction:+g} %")
        if e.bias_rad2_s2:
            parts.append(f"{e.bias_rad2_s2:+g} rad^2/s^2")
        err = "bias " + " ".join(parts)
    elif e.kind == "delay":
        err = f"{e.delay_s:g} s late"
    elif e.kind == "stuck":
        err = f"stuck at {e.stuck_at.replace('_', '-')}"
    else:
        err = f"reports {e.reported_air_content_pct:g} %"
    if e.kind != "delay" and e.t_s > 0:
        err += f" from {e.t_s:g} s"
    return f"{air}; {err}"


def diagnosis_labels(study: str | Path) -> dict[str, str] | None:
    """Scenario name -> :func:`describe_error` for a study (name, YAML, or a results folder
    with its ``resolved_config.yaml``); None when no scenario carries a diagnosis error."""
    from wtftc.params import Scenario

    p = Path(study)
    if p.is_dir():
        f = p / "resolved_config.yaml"
        if not f.exists():
            return None
        import yaml

        raw = yaml.safe_load(f.read_text()) or {}
        scen = {k: Scenario.model_validate(_undump(v)) for k, v in (raw.get("scenarios") or {}).items()}
    else:
        from wtftc.config import load_study

        scen = dict(load_study(str(study)).scenarios)
    if not any(sc.diagnosis_error is not None and sc.diagnosis_error.kind != "none" for sc in scen.values()):
        return None
    return {name: describe_error(sc) for name, sc in scen.items()}


def _undump(sc: dict) -> dict:
    """A dumped scenario (every field written) back to one the validators accept: the
    diagnosis error keeps only the fields that differ from their defaults."""
    from wtftc.params import DiagnosisError

    e = sc.get("diagnosis_error")
    if isinstance(e, dict):
        f = DiagnosisError.model_fields
        e = {k: v for k, v in e.items() if k == "kind" or (k in f and v is not None and v != f[k].default)}
        sc = {**sc, "diagnosis_error": e}
    return sc


@dataclass
class DiagnosisTable:
    """Normalised metrics, one row per scenario (``frame``), and how they were normalised."""

    frame: pd.DataFrame
    controllers: list[str]
    normalized_to: tuple[str, str]
    notes: list[str] = field(default_factory=list)

    def markdown(self) -> str:
        """Markdown: normalised int e^2 / int beta_dot^2 per controller, and the better of AFTC/PFTC."""
        c0, s0 = self.normalized_to
        head = "| scenario | air content; diagnosis |" + "".join(f" {c} |" for c in self.controllers)
        head += " lower int e^2 |\n|---|---|" + "---|" * (len(self.controllers) + 1) + "\n"
        rows = []
        for _, r in self.frame.iterrows():
            cells = []
            for c in self.controllers:
                a, b = r.get(f"{c}__ise_omega_g_norm", math.nan), r.get(f"{c}__ise_beta_dot_norm", math.nan)
                cells.append(f" {_f(a)} / {_f(b)} |")
            rows.append(f"| {r['scenario']} | {r['label']} |" + "".join(cells) + f" {r['better']} |")
        out = (
            f"Normalised to {c0} at {s0} (correct diagnosis); each cell: int e^2 / int beta_dot^2, "
            "mean over seeds.\n\n" + head + "\n".join(rows) + "\n"
        )
        if self.notes:
            out += "\n" + "\n".join(f"- {n}" for n in self.notes) + "\n"
        return out


def _f(v: float) -> str:
    if not math.isfinite(v):
        return "-"
    return f"{v:.3g}" if v < 100 else f"{v:.0f}"


def build_diagnosis_table(
    df: pd.DataFrame,
    labels: dict[str, str] | None = None,
    *,
    normalize: tuple[str, str] = ("aftc", "nominal7"),
    active: str = "aftc",
    passive: str = "pftc",
) -> DiagnosisTable:
    """Normalised diagnosis table from a study's ``metrics.csv`` frame.

    Parameters
    ----------
    df : pandas.DataFrame
        ``wtftc.report.load_metrics(study_dir)``.
    labels : dict, optional
        Scenario name -> description (:func:`describe_error`); the scenario order
        of the table follows this mapping, then the file.
    normalize : (controller, scenario)
        The case that is 1.00.
    active, passive : str
        Controllers compared in the last column.
    """
    labels = dict(labels or {})
    notes: list[str] = []
    ok = df[df.status == "ok"]
    bad = df[df.status != "ok"]
    for _, r in bad.iterrows():
        notes.append(f"{r['case_id']}: {r['status']} ({r.get('reason', '')}); left out of the means")
    c0, s0 = normalize
    ref = ok[(ok.controller == c0) & (ok.scenario == s0)]
    if ref.empty:
        raise ValueError(f"no results for the normalising case {c0} at {s0}; run it first")
    den = {m: float(ref[m].mean()) for m, _ in _METRICS}
    ctrls = list(dict.fromkeys(df.controller))
    scen = [s for s in labels if (df.scenario == s).any()] + [s for s in dict.fromkeys(df.scenario) if s not in labels]
    rows = []
    for s in scen:
        row: dict = {"scenario": s, "label": labels.get(s, "")}
        for c in ctrls:
            sub = ok[(ok.controller == c) & (ok.scenario == s)]
            for m, _ in _METRICS:
                mean = float(sub[m].mean()) if len(sub) else math.nan
                row[f"{c}__{m}"] = mean
                row[f"{c}__{m}_norm"] = mean / den[m]
            row[f"{c}__n_seeds"] = len(sub)
        a, p = row.get(f"{active}__ise_omega_g", math.nan), row.get(f"{passive}__ise_omega_g", math.nan)
        if math.isfinite(a) and math.isfinite(p):
            row["better"] = f"{active if a < p else passive} ({max(a, p) / min(a, p):.2f} x)"
        else:
            row["better"] = "-"
        rows.append(row)
    return DiagnosisTable(pd.DataFrame(rows), ctrls, normalize, notes)


def write_diagnosis_table(tab: DiagnosisTable, study_dir: Path) -> tuple[Path, Path]:
    """Write ``diagnosis_table.md`` and ``diagnosis_table.csv`` into the study folder."""
    d = Path(study_dir)
    md, csv = d / "diagnosis_table.md", d / "diagnosis_table.csv"
    md.write_text(tab.markdown())
    tab.frame.to_csv(csv, index=False)
    return md, csv
