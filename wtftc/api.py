"""The Python API: one import, the same cases, seeds and files as the command line.

Everything here is re-exported by :mod:`wtftc` (lazily, so ``import wtftc``
stays fast)::

    import wtftc
    r = wtftc.simulate("fault15", "aftc", duration=600.0, seed=0)  # names or config objects
    r.status, r.metrics                  # dict of every metric with units
    r.to_pandas(); r.to_xarray(); r.plot()
    s = wtftc.run_study("table1", jobs=2)  # same cases, seeds and files as the CLI
    df = wtftc.load_results("table1")      # metrics DataFrame, units in df.attrs
    c = wtftc.read_controller("results/controllers/aftc.h5")
    G = c.to_statespace({"theta_op": 20.0, "theta_f": 100.0}, units="SI")  # python-control

Seeds. ``simulate(..., seed=k)`` is seed *index* k of the study (default
``table1``): the run's seed is ``SeedSequence(root_seed, spawn_key=(k, wind
hash))`` (:func:`wtftc.sim.runner.case_seed`) with the study's root seed, so
``wtftc.simulate("nominal7", "reference", duration=60.0, seed=0)`` gives the
metrics of the CLI case ``nominal7-60s__reference__s000`` of ``wtftc simulate
--scenario nominal7 --controller reference --duration 60``, bit for bit.

Examples
--------
A 10 s run of the reference PI (no synthesis needed):

>>> import wtftc
>>> r = wtftc.simulate("nominal7", "reference", duration=10.0, seed=0)
>>> r.status, r.case_id
('ok', 'nominal7-10s__reference__s000')
>>> r.metrics["simulated_time"]
Metric(value=10.0, unit='s')
>>> r.metrics["ise_omega_g"].unit
'rad^2/s'
>>> df = r.to_pandas()
>>> list(df.columns[:4]), df.index.name, df.attrs["units"]["omega_g"]
(['omega_g', 'omega_r', 'beta_1', 'beta_2'], 't', 'rad/s')
>>> len(df) == r.result.t.size == 100   # 10 Hz storage of a 100 Hz run: t = 0, 0.1, .., 9.9 s
True

Config objects instead of names (the duration defaults to the study's, 5000 s
for ``table1``, as on the command line; give it to run shorter):

>>> sc = wtftc.load_scenario("nominal7")
>>> cfg = wtftc.load_controller_config("reference").model_copy(update={"kp": 3.0})
>>> r2 = wtftc.simulate(sc, cfg, duration=5.0)
>>> r2.case_id, r2.metrics["simulated_time"].value
('nominal7-5s__reference__s000', 5.0)

Bad names fail at once, naming the allowed values:

>>> wtftc.simulate("nominal8", "reference")
Traceback (most recent call last):
...
wtftc.errors.ConfigError: scenario 'nominal8': unknown scenario 'nominal8' (did you mean 'nominal7'? ...
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

__all__ = [
    "Metric",
    "Run",
    "StudyRun",
    "Controller",
    "simulate",
    "run_study",
    "load_results",
    "read_controller",
    "load_scenario",
    "load_turbine",
    "load_study",
    "load_controller_config",
    "deprecated_load_controller",
]


class Metric(NamedTuple):
    """One metric of a run: its value and its unit (``"rad^2/s"``, ``"deg^2/s"``, ...)."""

    value: float
    unit: str

    def __str__(self) -> str:
        return f"{self.value:.6g} {self.unit}"


# --------------------------------------------------------------------------- configs


def load_scenario(name_or_path):
    """A scenario config by name (``fault15``) or YAML path (:func:`wtftc.config.load_scenario`)."""
    from wtftc.config import load_scenario as f

    return f(name_or_path)


def load_turbine(name_or_path):
    """A turbine config by name (``sloth2010``) or YAML path."""
    from wtftc.config import load_turbine as f

    return f(name_or_path)


def load_study(name_or_path):
    """A resolved study by name (``table1``) or YAML path."""
    from wtftc.config import load_study as f

    return f(name_or_path)


def load_controller_config(name_or_path):
    """A controller *config* (YAML: gains, weights) by name (``aftc``) or path.

    Not to be confused with :func:`read_controller`, which reads a synthesised
    controller (HDF5).
    """
    from wtftc.config import load_controller as f

    return f(name_or_path)


def _scenario(obj):
    from wtftc.params import Scenario

    if isinstance(obj, Scenario):
        return obj.name, obj
    if isinstance(obj, str | Path):
        sc = load_scenario(obj)
        return (sc.name if _is_path(obj) else str(obj)), sc
    raise TypeError(f"scenario: expected a name, a YAML path or a wtftc.params.Scenario (got {type(obj).__name__})")


def _controller(obj):
    from wtftc.config import LPVControllerConfig, ReferenceControllerConfig, RoscoControllerConfig

    if isinstance(obj, LPVControllerConfig | ReferenceControllerConfig | RoscoControllerConfig):
        return obj.name, obj
    if isinstance(obj, str | Path):
        cfg = load_controller_config(obj)
        return (cfg.name if _is_path(obj) else str(obj)), cfg
    raise TypeError(f"controller: expected a name, a YAML path or a controller config (got {type(obj).__name__})")


def _is_path(obj) -> bool:
    s = str(obj)
    return isinstance(obj, Path) or s.endswith((".yaml", ".yml")) or "/" in s


# --------------------------------------------------------------------------- one run


@dataclass
class Run:
    """One simulated case: its identity, its metrics with units and the time series.

    Attributes
    ----------
    case_id : str
        The CLI's name of the same case (``<scenario>__<controller>__s<k>``).
    status : str
        ``"ok"`` or ``"diverged"`` (then ``reason`` says why).
    metrics : dict of str to Metric
        Every metric of ``metrics.csv`` (:data:`wtftc.metrics.METRIC_UNITS`), with its unit.
    seed_index, seed : int
        Which seed of the study, and the derived kernel seed [-].
    result : wtftc.sim.result.SimResult
        The decimated series (``r.result.omega_g``; also ``r.omega_g``).
    row : dict
        The full ``metrics.csv`` row of the case.
    """

    case_id: str
    status: str
    reason: str
    metrics: dict[str, Metric]
    seed_index: int
    seed: int
    result: Any
    row: dict

    def __getattr__(self, name: str):
        # series and run attributes (t, omega_g, beta, v_hat, ...) come from the SimResult
        if name.startswith("_") or name == "result":
            raise AttributeError(name)
        return getattr(self.result, name)

    def to_pandas(self):
        """The series as a DataFrame indexed by time [s] (see :meth:`SimResult.to_pandas`)."""
        return self.result.to_pandas()

    def to_xarray(self):
        """The series as an ``xarray.Dataset`` (needs the ``xarray`` extra)."""
        ds = self.result.to_xarray()
        ds.attrs.update({"case_id": self.case_id, "seed_index": self.seed_index, "seed": str(self.seed)})
        return ds

    def plot(self, **kw):
        """Speed, pitch and wind against time (see :meth:`SimResult.plot`); returns the figure."""
        kw.setdefault("title", self.case_id)
        return self.result.plot(**kw)

    def __repr__(self) -> str:
        m = self.metrics
        core = ", ".join(f"{k}={m[k]}" for k in ("ise_omega_g", "ise_beta_dot") if k in m)
        why = f", reason={self.reason!r}" if self.reason else ""
        return f"Run({self.case_id!r}, status={self.status!r}{why}, {core})"


def simulate(
    scenario,
    controller,
    *,
    duration: float | None = None,
    seed: int = 0,
    study: str = "table1",
    turbine=None,
    root_seed: int | None = None,
    root: str | Path | None = None,
) -> Run:
    """Simulate one case, exactly as ``wtftc simulate`` would.

    Parameters
    ----------
    scenario : str, pathlib.Path or wtftc.params.Scenario
        A scenario name (``fault15``), YAML path or config object.
    controller : str, pathlib.Path or controller config
        ``aftc``, ``pftc``, ``reference``, ... or a config object. An LPV
        controller is synthesised first if it is not in the cache (about a
        minute for an AFTC, one to three minutes for a PFTC; as ``wtftc simulate`` does).
    duration : float, optional
        Simulated time [s] (default: the study's, else the scenario's).
    seed : int
        Seed index (0, 1, ...), as the CLI's ``s000``, ``s001`` [-].
    study : str
        The study that gives the turbine, the root seed and the storage
        decimation (default ``table1``, as the CLI).
    turbine : wtftc.params.Turbine or str, optional
        Overrides the study's turbine.
    root_seed : int, optional
        Overrides the study's root seed.
    root : str or pathlib.Path, optional
        The results root, the folder that holds ``results/controllers/``
        (default: the current folder, as the CLI).

    Returns
    -------
    Run
    """
    from wtftc.metrics import METRIC_UNITS, run_metrics
    from wtftc.sim.factory import build_controller
    from wtftc.sim.kernel import simulate as kernel_simulate
    from wtftc.sim.runner import execute_row_base, make_case
    from wtftc.sim.sweep import study_root_entropy

    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise ValueError(f"seed: expected a seed index >= 0 (an int; got {seed!r})")
    if duration is not None and not (math.isfinite(float(duration)) and float(duration) > 0):
        raise ValueError(f"duration: must be > 0 s (got {duration!r})")
    st = load_study(study)
    sname, sc = _scenario(scenario)
    cname, cfg = _controller(controller)
    tb = st.turbine if turbine is None else (load_turbine(turbine) if isinstance(turbine, str | Path) else turbine)
    spec = build_controller(cfg, tb, sc, root=Path.cwd() if root is None else Path(root))
    if spec.name != cname:
        import dataclasses

        spec = dataclasses.replace(spec, name=cname)
    if duration is None:
        duration = st.duration if st.duration is not None else sc.duration
    case = make_case(
        study="simulate", turbine=tb, scenario=sc, controller_cfg=cfg, spec=spec, seed_index=int(seed),
        root_entropy=study_root_entropy(st.root_seed if root_seed is None else root_seed),
        duration=float(duration), decimation=st.decimation, scenario_name=sname,
    )
    res = kernel_simulate(case.turbine, case.scenario, case.controller, seed=case.seed,
                          duration=case.duration, decimation=case.decimation)
    vals = run_metrics(res, case.turbine.generator.rated_speed)
    row = execute_row_base(case)
    row.update(vals)
    row.update(status=str(res.status), reason=str(res.reason or ""), wall_time=res.wall_time,
               kernel_time=res.kernel_time)
    metrics = {k: Metric(float(vals[k]), METRIC_UNITS[k]) for k in METRIC_UNITS if k in vals}
    return Run(case.case_id, str(res.status), str(res.reason or ""), metrics, case.seed_index, case.seed, res, row)


# --------------------------------------------------------------------------- studies


@dataclass
class StudyRun:
    """What :func:`run_study` did: the sweep summary and where the files are."""

    study: str
    out_dir: Path
    summary: Any

    @property
    def metrics(self):
        """The study's ``metrics.csv`` as a DataFrame (:func:`load_results`)."""
        return load_results(self.out_dir)

    def __repr__(self) -> str:
        s = self.summary
        ok = s.total - s.failed - s.diverged
        return (f"StudyRun({self.study!r}, {s.total} cases: {ok} ok, {s.diverged} diverged, {s.failed} failed; "
                f"{s.ran} run, " + (f"{s.reused} reused, " if s.reused else "")
                + f"{s.skipped} already done, {s.wall_time:.1f} s -> '{self.out_dir}')")


def run_study(
    study: str = "table1",
    *,
    jobs: int | None = None,
    out: str | Path | None = None,
    executor: str = "local",
    scheduler: str | None = None,
    progress=None,
    reuse: bool = True,
) -> StudyRun:
    """Run a study's cases and store them, exactly as ``wtftc simulate --study STUDY``.

    Same plan (:func:`wtftc.sim.sweep.plan_from_config`), seeds, files
    (``results/<study>/cases/``, ``metrics.csv``) and resume logic as the CLI:
    finished cases are skipped.

    Parameters
    ----------
    study : str
        Study name or YAML path.
    jobs : int, optional
        Worker processes (default: the CPU count).
    out : str or pathlib.Path, optional
        Output folder (default: the study's).
    executor : str
        ``"local"`` or ``"dask"`` (then ``scheduler`` is its address).
    progress : callable, optional
        Called with a :class:`wtftc.sim.sweep.SweepProgress` after every case.
    reuse : bool
        Take a case that another study's folder beside ``out`` holds with the
        same config hash instead of running it again (as the CLI; False: as
        ``--no-reuse``, :func:`wtftc.sim.sweep.run_sweep`).
    """
    from wtftc.errors import ConfigError
    from wtftc.sim.executors import make_executor
    from wtftc.sim.sweep import plan_from_config, run_sweep

    if executor not in ("local", "dask"):
        raise ConfigError([f"executor: unknown executor '{executor}' (expected one of: local, dask)"])
    if executor == "dask" and not scheduler:
        raise ConfigError(["scheduler: executor 'dask' needs a scheduler address (tcp://HOST:PORT)"])
    plan = plan_from_config(study=study, out=Path(out) if out is not None else None, root=Path.cwd())
    ex = make_executor(executor, jobs=jobs, scheduler=scheduler)
    try:
        summary = run_sweep(plan, ex, progress=progress, reuse=reuse)
    finally:
        ex.close()
    return StudyRun(plan.study, plan.out_dir, summary)


def load_results(study_or_folder: str | Path = "table1"):
    """A study's ``metrics.csv`` as a DataFrame; ``df.attrs["units"]`` maps columns to units.

    Parameters
    ----------
    study_or_folder : str or pathlib.Path
        A study name or YAML (its results folder), or a folder holding ``metrics.csv``.
    """
    from wtftc.report import load_metrics, study_location
    from wtftc.sim.runner import ROW_UNITS

    p = Path(study_or_folder)
    folder = p if (p.is_dir() and (p / "metrics.csv").exists()) else study_location(study_or_folder).path
    df = load_metrics(folder)
    df.attrs["units"] = {k: v for k, v in ROW_UNITS.items() if k in df.columns}
    df.attrs["source"] = str(Path(folder) / "metrics.csv")
    return df


# --------------------------------------------------------------------------- controllers


class Controller:
    """A synthesised LPV controller (HDF5), with python-control views.

    Wraps :class:`wtftc.lpv.controller.LoadedController` (every attribute of it is
    available: ``parameters``, ``gamma``, ``gamma_at``, ``controller``,
    ``generalized_plant``, ``scaling``, ...) and adds :meth:`to_statespace`
    and :meth:`plant_statespace`.
    """

    def __init__(self, loaded):
        self._c = loaded

    def __getattr__(self, name: str):
        if name.startswith("__") or name == "_c":
            raise AttributeError(name)
        return getattr(self._c, name)

    def __repr__(self) -> str:
        ps = ", ".join(f"{q.name}{'' if q.measured else ' (unmeasured)'}" for q in self._c.parameters)
        return f"Controller({self._c.name!r}, gamma={self._c.gamma:.4g}, parameters: {ps}; '{self._c.path}')"

    def _check_point(self, p: dict, *, need_all: bool) -> None:
        if not isinstance(p, dict):
            raise TypeError(f"p: expected a dict of parameter values (got {type(p).__name__})")
        names = [q.name for q in self._c.parameters]
        unknown = [k for k in p if k not in names]
        if unknown:
            raise KeyError(f"unknown parameter(s) {', '.join(map(repr, unknown))} (expected {names})")
        for q in self._c.parameters:
            if q.name not in p:
                if need_all or q.measured:
                    raise KeyError(f"parameter {q.name!r} missing (expected {names})")
                continue
            v = float(p[q.name])
            lo, hi = q.range
            if not (lo - 1e-9 * abs(hi - lo) <= v <= hi + 1e-9 * abs(hi - lo)):
                raise ValueError(f"{q.name} = {v:g} {q.unit} is outside the design range [{lo:g}, {hi:g}] {q.unit}")

    def to_statespace(self, p: dict, units: str = "SI"):
        """The continuous-time controller at ``p`` as a ``control.StateSpace``, u = K(s) y.

        Parameters
        ----------
        p : dict
            Scheduling point, e.g. ``{"theta_op": 20.0, "theta_f": 100.0}``
            [m/s, rad^2/s^2]; only the measured parameters are needed (the
            PFTC does not schedule on theta_f). Outside the design range: ValueError.
        units : str
            ``"SI"``: inputs ``omega_g`` [rad/s], ``omega_r`` [rad/s], ``beta``
            [rad], output ``beta_ref`` [rad] (deviations from the operating
            trajectory; positive feedback, as the run time applies it).
            ``"synthesis"``: the scaled signals of the synthesis (y_s = T_y^-1 y,
            u = T_u u_s).

        Examples
        --------
        >>> c = wtftc.read_controller(aftc_path)
        >>> G = c.to_statespace({"theta_op": 20.0, "theta_f": 100.0}, units="SI")
        >>> G.input_labels, G.output_labels, G.nstates
        (['omega_g', 'omega_r', 'beta'], ['beta_ref'], 11)
        >>> c.to_statespace({"theta_op": 30.0, "theta_f": 100.0})
        Traceback (most recent call last):
        ...
        ValueError: theta_op = 30 m/s is outside the design range [18, 25] m/s
        """
        import control

        if units not in ("SI", "synthesis"):
            raise ValueError(f"units: expected 'SI' or 'synthesis' (got {units!r})")
        self._check_point(p, need_all=False)
        full = {q.name: float(p.get(q.name, 0.5 * sum(q.range))) for q in self._c.parameters}
        Ac, Bc, Cc, Dc = (np.asarray(m, float) for m in self._c.controller(full))
        sc = self._c.scaling
        yn = list(sc.get("y_names", ["omega_g", "omega_r", "beta"]))
        un = list(sc.get("u_names", ["beta_ref"]))
        if units == "SI":
            tyi = np.diag(1.0 / np.asarray(sc["T_y"], float).ravel())
            tu = np.diag(np.asarray(sc["T_u"], float).ravel())
            Bc, Cc, Dc = Bc @ tyi, tu @ Cc, tu @ Dc @ tyi
        else:
            yn = [f"{n}_s" for n in yn]
            un = [f"{n}_s" for n in un]
        return control.ss(Ac, Bc, Cc, Dc, inputs=yn, outputs=un,
                          states=[f"x_c{i}" for i in range(Ac.shape[0])], name=f"K_{self._c.name}")

    def plant_statespace(self, p: dict):
        """The generalised plant of the synthesis at ``p`` (all parameters) as a ``control.StateSpace``.

        Synthesis coordinates; inputs ``w`` then ``u``, outputs ``z`` then ``y``
        (D22 = 0). Closing it with ``to_statespace(p, units="synthesis")``
        (positive feedback, u = K y) gives the closed loop ``wtftc verify`` checks.
        """
        import control

        self._check_point(p, need_all=True)
        A, B1, B2, C1, C2, D11, D12, D21 = (np.asarray(m, float) for m in self._c.generalized_plant(p))
        sc = self._c.scaling
        wn = list(sc.get("w_names", [f"w{i}" for i in range(B1.shape[1])]))
        zn = list(sc.get("z_names", [f"z{i}" for i in range(C1.shape[0])]))
        yn = [f"{n}_s" for n in sc.get("y_names", [f"y{i}" for i in range(C2.shape[0])])]
        un = [f"{n}_s" for n in sc.get("u_names", ["u"])]
        B = np.hstack([B1, B2])
        C = np.vstack([C1, C2])
        D = np.block([[D11, D12], [D21, np.zeros((C2.shape[0], B2.shape[1]))]])
        states = list(sc.get("state_names", [f"x{i}" for i in range(A.shape[0])]))
        if len(states) != A.shape[0]:
            states = [f"x{i}" for i in range(A.shape[0])]
        return control.ss(A, B, C, D, inputs=wn + un, outputs=zn + yn, states=states, name=f"P_{self._c.name}")


def read_controller(path: str | Path) -> Controller:
    """Read a synthesised controller (``results/controllers/aftc.h5``)."""
    from wtftc.lpv.controller import load_controller

    return Controller(load_controller(path))


def deprecated_load_controller(path):
    """``wtftc.load_controller``: deprecated alias of :func:`read_controller` (removed in 0.3)."""
    warnings.warn(
        "wtftc.load_controller is deprecated and will be removed in wtftc 0.3: use wtftc.read_controller "
        "(a synthesised controller, HDF5) or wtftc.load_controller_config (a controller config, YAML)",
        DeprecationWarning, stacklevel=2,
    )
    from wtftc.lpv.controller import load_controller

    return load_controller(path)
