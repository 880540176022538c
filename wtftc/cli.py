"""The ``wtftc`` command line. The only module that talks to the user.

Every command is one thin function: it parses options, calls one library
function (imported lazily inside the body, so a module that does not exist
yet cannot break ``wtftc --help``) and prints the result. Errors never show
a traceback (set ``WTFTC_DEBUG=1`` to see one):

- :class:`wtftc.errors.ConfigError`: one ``file:line: key: message`` line per
  problem on stderr, exit code 2;
- :class:`wtftc.errors.NotYetImplemented`, or an import of a wtftc module that
  does not exist yet: ``not yet implemented (issue N)``, exit code 1;
- missing files and other expected errors: one line, exit code 1.

To fill in a command: replace the ``raise NotYetImplemented(...)`` line of its
body with the lazy import and the call; keep the signature.
"""

import enum
import functools
import os
import signal
import sys
import warnings
from pathlib import Path
from typing import Annotated

import typer

from wtftc.errors import ConfigError, Interrupted, NotYetImplemented, UsageError, WtftcError

# cvxpy warns "Solution may be inaccurate" for status optimal_inaccurate; the CLI shows
# that status as data in the synthesis/verify tables, so the line-numbered warning is noise.
warnings.filterwarnings("ignore", message="Solution may be inaccurate", category=UserWarning)

_show_warning = warnings.showwarning


def _cli_showwarning(message, category, filename, lineno, file=None, line=None):
    """wtftc's own warnings (e.g. CacheWarning: why a controller is re-synthesised or
    repaired) as one ``wtftc: warning:`` line; others as Python shows them."""
    if getattr(category, "__module__", "").startswith("wtftc"):
        _err(f"wtftc: warning: {message}")
        return
    _show_warning(message, category, filename, lineno, file, line)


warnings.showwarning = _cli_showwarning

app = typer.Typer(
    name="wtftc",
    help=(
        "Design, verify and compare fault-tolerant LPV controllers for wind turbines "
        "(Sloth, Esbensen & Stoustrup, ACC 2010)."
    ),
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    context_settings={"help_option_names": ["-h", "--help"]},
)
config_app = typer.Typer(
    help="Inspect configurations.", no_args_is_help=True, pretty_exceptions_enable=False
)
app.add_typer(config_app, name="config")

# Which issue brings a wtftc module that may not exist yet (for the error message).
_MODULE_ISSUE = {
    "wtftc.config": 2,
    "wtftc.turbine": 3,
    "wtftc.wind": 3,
    "wtftc.sim.kernel": 3,
    "wtftc.sim.result": 3,
    "wtftc.sim.reference": 3,
    "wtftc.plots": 3,
    "wtftc.control.wind_estimator": 4,
    "wtftc.control.factory": 4,
    "wtftc.metrics": 4,
    "wtftc.sim.runner": 4,
    "wtftc.report": 4,
    "wtftc.lpv": 5,
    "wtftc.cache": 5,
    "wtftc.control.fault_estimator": 7,
    "wtftc.sim.sweep": 8,
    "wtftc.sim.executors": 8,
}


def _issue_of(module: str) -> int | None:
    for prefix, issue in sorted(_MODULE_ISSUE.items(), key=lambda kv: -len(kv[0])):
        if module == prefix or module.startswith(prefix + "."):
            return issue
    return None


def _err(line: str) -> None:
    typer.echo(line, err=True)


def _passthrough() -> tuple[type[BaseException], ...]:
    """The exceptions that carry an exit of the CLI framework itself (``typer.Exit``,
    ``Abort``, usage errors): typer >= 0.29 bundles its own click, so its classes are
    not click's; both sets are passed through when click is installed too."""
    out: list[type[BaseException]] = [typer.Exit, typer.Abort]
    for mod in ("typer._click.exceptions", "click.exceptions"):
        try:
            m = __import__(mod, fromlist=["Exit"])
        except ImportError:
            continue
        out += [getattr(m, n) for n in ("Exit", "Abort", "ClickException") if hasattr(m, n)]
    return tuple(dict.fromkeys(out))


_PASSTHROUGH = _passthrough()

#: Signals a batch system or ``timeout``/``kill`` sends; each behaves like Ctrl-C.
_TERM_SIGNALS = tuple(getattr(signal, n) for n in ("SIGTERM", "SIGHUP") if hasattr(signal, n))


#: Signals received and not yet acted on. Raising from a signal handler can be swallowed
#: (the exception lands in a weakref callback or a __del__: "Exception ignored in ..."),
#: so the signal is also recorded here and re-raised at the next progress report or
#: when the body returns: a SIGTERM is never lost.
_PENDING: list[int] = []


def _on_signal(signum, frame):  # noqa: ARG001 - signal handler signature
    _PENDING.append(int(signum))
    raise Interrupted(signum)


def _raise_pending() -> None:
    """Re-raise a signal whose exception was swallowed (see :data:`_PENDING`)."""
    if _PENDING:
        raise Interrupted(_PENDING[0])


def _on_late_signal(signum, frame):  # noqa: ARG001 - signal handler signature
    """A signal after the command body returned: everything is written; exit quietly at once."""
    try:  # os.write: no buffered I/O inside a signal handler (it may interrupt a print)
        os.write(2, f"\nwtftc: stopped by {signal.Signals(signum).name} after the command finished; "
                    "all results are saved\n".encode())
    finally:
        os._exit(128 + int(signum))


def _install_signal_handlers(handler=None) -> None:
    """SIGTERM/SIGHUP raise :class:`~wtftc.errors.Interrupted` (a KeyboardInterrupt) in the
    main thread, so the sweep stores its finished cases and stops its workers as on Ctrl-C.
    After the body (``handler`` = :func:`_on_late_signal`) they exit quietly at once."""
    import threading

    if threading.current_thread() is not threading.main_thread():
        return
    for sig in _TERM_SIGNALS:
        try:
            signal.signal(sig, handler or _on_signal)
        except (OSError, ValueError):  # pragma: no cover - e.g. not allowed here
            pass


def _handled(fn):
    """Run a command body; turn expected errors into one-line messages."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        _install_signal_handlers()
        _PENDING.clear()
        try:
            out = fn(*args, **kwargs)
            _raise_pending()
            return out
        except _PASSTHROUGH:
            raise
        except Exception as exc:  # noqa: BLE001 - the one place that reports errors
            if os.environ.get("WTFTC_DEBUG"):
                raise
            code = _report(exc)
            raise typer.Exit(code) from None
        except KeyboardInterrupt as exc:
            # Everything finished is already on disk (atomic per-case files, metrics.csv).
            # Exit at once: CPython's atexit hook joins the process pool's manager thread
            # without a timeout, and after the workers are killed that join can hang
            # (seen once in CI under load: the process outlived SIGINT by > 120 s).
            signum = exc.signum if isinstance(exc, Interrupted) else signal.SIGINT
            what = signal.Signals(signum).name if signum != signal.SIGINT else "interrupted"
            _err(f"wtftc: {what if what == 'interrupted' else 'stopped by ' + what}; finished cases "
                 "are saved, re-run the same command to resume")
            sys.stdout.flush()
            sys.stderr.flush()
            os._exit(128 + int(signum))
        finally:
            _install_signal_handlers(_on_late_signal)

    return wrapper


def _report(exc: Exception) -> int:
    """Print ``exc`` as one line (or one line per config problem); return the exit code."""
    if isinstance(exc, ConfigError):
        for line in exc.problems:
            _err(line)
        n = len(exc.problems)
        _err(f"wtftc: {n} configuration problem{'s' if n != 1 else ''}")
        return 2
    if _is_user_file_error(exc):
        _err(f"wtftc: {exc}")
        return 2
    if isinstance(exc, NotYetImplemented):
        _err(str(exc))
        return exc.exit_code
    if isinstance(exc, WtftcError):
        _err(f"wtftc: {exc}")
        return exc.exit_code
    if isinstance(exc, ImportError):
        mod = exc.name or ""
        issue = _issue_of(mod)
        if mod.startswith("wtftc") and issue is not None:
            _err(f"wtftc: {mod} is not yet implemented (issue {issue})")
            return 1
        if not mod.startswith("wtftc"):
            _err(f"wtftc: missing dependency '{mod}' ({exc}); try: pip install -e '.[dask]'")
            return 1
    if isinstance(exc, FileNotFoundError):
        _err(f"wtftc: file not found: {exc.filename or exc}")
        return 1
    if isinstance(exc, IsADirectoryError):
        _err(f"wtftc: is a directory, expected a file: {exc.filename or exc}")
        return 1
    if isinstance(exc, PermissionError):
        _err(f"wtftc: permission denied: {exc.filename or exc}")
        return 1
    if isinstance(exc, OSError):
        _err(f"wtftc: {exc.strerror or exc}: {exc.filename or ''}".rstrip(": "))
        return 1
    _err(
        f"wtftc: internal error: {type(exc).__name__}: {exc} "
        "(set WTFTC_DEBUG=1 for the traceback, and please report it)"
    )
    return 1


def _is_user_file_error(exc: Exception) -> bool:
    """A bad file or value the user gave, raised below the config layer (exit 2)."""
    if isinstance(exc, UsageError):
        return True
    try:
        from wtftc.turbine.aero import SurfaceError
    except ImportError:  # pragma: no cover
        return False
    return isinstance(exc, SurfaceError)


def _split(values: list[str] | None) -> list[str] | None:
    """``["a,b", "c"]`` -> ``["a", "b", "c"]``; ``None`` stays ``None``."""
    if values is None:
        return None
    out = [v.strip() for item in values for v in item.split(",") if v.strip()]
    return out or None


def _version_callback(value: bool) -> None:
    if value:
        from wtftc import __version__

        typer.echo(f"wtftc {__version__}")
        raise typer.Exit()


@app.callback()
def main(
    version: Annotated[
        bool,
        typer.Option("--version", callback=_version_callback, is_eager=True, help="Print the version."),
    ] = False,
) -> None:
    """Design, verify and compare fault-tolerant LPV controllers for wind turbines."""


# --------------------------------------------------------------------------- config (issue 2)


class ConfigKind(enum.StrEnum):
    turbine = "turbine"
    scenario = "scenario"
    controller = "controller"
    study = "study"


@app.command()
@_handled
def validate(
    configs: Annotated[
        list[Path], typer.Argument(help="YAML files to check (turbine, scenario, controller or study).")
    ],
    kind: Annotated[
        ConfigKind | None,
        typer.Option(help="Treat every file as this kind (default: from its folder or content)."),
    ] = None,
) -> None:
    """Check configuration files; report every problem at once (exit code 2 on any)."""
    from wtftc.config import validate_files

    results = validate_files(configs, kind=kind.value if kind else None)
    problems: list[str] = []
    for res in results:
        if res.problems:
            problems.extend(res.problems)
        else:
            typer.echo(f"{res.path}: ok ({res.kind} '{res.name}')")
    if problems:
        raise ConfigError(problems)


@config_app.command("show")
@_handled
def config_show(
    name: Annotated[str, typer.Argument(help="A config name (fault15, aftc, table1, ...) or a YAML path.")],
    kind: Annotated[
        ConfigKind | None, typer.Option(help="Which kind of config NAME is, if ambiguous.")
    ] = None,
) -> None:
    """Print the resolved config, with every default filled in, as YAML."""
    from wtftc.config import show_config

    typer.echo(show_config(name, kind=kind.value if kind else None), nl=False)


@config_app.command("list")
@_handled
def config_list() -> None:
    """List the named configs on the search path."""
    from wtftc.config import available

    for k in ("turbine", "scenario", "controller", "study"):
        typer.echo(f"{k}: {', '.join(available(k)) or '(none)'}")


# --------------------------------------------------------------------------- synthesis (issues 5, 6)


@app.command()
@_handled
def synthesize(
    controller: Annotated[
        str,
        typer.Option(help="LPV controller name(s), comma-separated (aftc, pftc, your own), or 'all': "
                          "every LPV controller config on the search path."),
    ] = "all",
    force: Annotated[bool, typer.Option(help="Re-solve even if a cached controller matches.")] = False,
) -> None:
    """Synthesise the LPV controllers (LMIs) into results/controllers/."""
    from wtftc.lpv.cli_support import synthesis_names, synthesize_targets

    for line in synthesize_targets(synthesis_names(controller), force=force):
        typer.echo(line)


@app.command()
@_handled
def verify(
    file: Annotated[Path, typer.Argument(help="A synthesised controller, results/controllers/NAME.h5.")],
) -> None:
    """Independently check a synthesised controller's certificate on a dense grid."""
    from wtftc.lpv.cli_support import verify_lines

    if not file.exists():
        raise FileNotFoundError(2, "No such file", str(file))
    passed, lines = verify_lines(file)
    for line in lines:
        typer.echo(line)
    if not passed:
        raise typer.Exit(1)


# --------------------------------------------------------------------------- simulation (issues 4, 8)


class Executor(enum.StrEnum):
    local = "local"
    dask = "dask"


@app.command()
@_handled
def simulate(
    study: Annotated[str | None, typer.Option(help="Study name or YAML path (e.g. table1).")] = None,
    scenario: Annotated[
        list[str] | None, typer.Option(help="Scenario name(s), comma separated or repeated.")
    ] = None,
    controller: Annotated[
        list[str] | None, typer.Option(help="Controller name(s), comma separated or repeated.")
    ] = None,
    duration: Annotated[
        float | None, typer.Option(help="Simulated time [s]; overrides the scenario/study.", min=0.0)
    ] = None,
    seeds: Annotated[int | None, typer.Option(help="Number of seeds per case.", min=1)] = None,
    out: Annotated[Path | None, typer.Option(help="Output folder (default results/<study>).")] = None,
    jobs: Annotated[
        int | None, typer.Option("--jobs", "-j", help="Parallel worker processes (default: the CPU count).", min=1)
    ] = None,
    executor: Annotated[Executor, typer.Option(help="Where the runs execute.")] = Executor.local,
    scheduler: Annotated[
        str | None, typer.Option(help="Dask scheduler address (with --executor dask).")
    ] = None,
) -> None:
    """Simulate controllers x scenarios (a study, or the given names) and store the results.

    Defaults come from the study (table1). With --scenario/--controller/--duration/--seeds
    and no --study or --out, results go to results/simulate. Finished cases are kept:
    re-running skips them (and re-runs stale or corrupt ones).
    """
    from wtftc.sim.executors import capped_jobs, make_executor
    from wtftc.sim.sweep import check_resources, plan_from_config, run_sweep

    if executor == Executor.dask and not scheduler:
        raise ConfigError(["--scheduler: --executor dask needs a scheduler address (tcp://HOST:PORT)"])
    empty = [f"--{k}: no names given (got {v!r}; expected names, comma separated)"
             for k, v in (("scenario", scenario), ("controller", controller))
             if v is not None and _split(v) is None]
    if empty:  # an empty list must not silently mean "the study's defaults"
        raise ConfigError(empty)
    plan = plan_from_config(
        study=study, scenarios=_split(scenario), controllers=_split(controller),
        duration=duration, seeds=seeds, out=out,
    )
    n_jobs = jobs
    if executor == Executor.local:
        n_jobs, why = capped_jobs(jobs, len(plan.cases))
        if why:
            _err(f"wtftc: {why}")
    check_resources(plan, n_jobs or 1)  # before any worker starts
    if executor == Executor.dask:
        from wtftc.sim.executors import check_scheduler_address

        check_scheduler_address(scheduler)
        _err(f"wtftc: connecting to the Dask scheduler {scheduler} (up to 30 s)")
    ex = make_executor(executor.value, jobs=n_jobs, scheduler=scheduler)
    _err(f"wtftc: {len(plan.cases)} case(s) -> {plan.out_dir} ({ex.name}, {ex.jobs} worker(s))")
    try:
        with _SweepProgressView(len(plan.cases)) as view:
            summary = run_sweep(plan, ex, progress=view.update)
    except BaseException:
        getattr(ex, "abort", ex.close)()  # an interrupt never waits for the cases in flight
        raise
    ex.close()
    _print_metrics_table(summary.rows)
    typer.echo(
        f"{summary.ran} run, {summary.skipped} already done, {summary.diverged} diverged, "
        f"{summary.failed} failed in {summary.wall_time:.1f} s -> {summary.metrics_csv}"
    )
    if summary.failed:
        bad = [r["case_id"] for r in summary.rows if r.get("status") == "failed"]
        reason = next(r.get("reason") for r in summary.rows if r.get("status") == "failed")
        raise WtftcError(f"{len(bad)} case(s) failed ({', '.join(bad[:5])}{', ...' if len(bad) > 5 else ''}): {reason}")


class _SweepProgressView:
    """Renders sweep progress: a rich bar on a terminal, plain log lines otherwise."""

    def __init__(self, total: int):
        self.total = total
        self.tty = sys.stderr.isatty()
        self._bar = None
        self._task = None

    def __enter__(self):
        if self.tty:
            from rich.console import Console
            from rich.progress import (
                BarColumn,
                MofNCompleteColumn,
                Progress,
                TextColumn,
                TimeElapsedColumn,
                TimeRemainingColumn,
            )

            self._bar = Progress(
                TextColumn("[bold]simulate"), BarColumn(), MofNCompleteColumn(),
                TimeElapsedColumn(), TextColumn("ETA"), TimeRemainingColumn(),
                TextColumn("{task.fields[extra]}"), console=Console(stderr=True), transient=False,
            )
            self._bar.start()
            self._task = self._bar.add_task("cases", total=self.total, extra="")
        return self

    def update(self, p) -> None:
        _raise_pending()
        extra = f"failed {p.failed}, diverged {p.diverged}"
        if self._bar is not None:
            if p.message:
                self._bar.console.print(f"wtftc: {p.message}")
            self._bar.update(self._task, completed=p.done, extra=extra)
            return
        if p.message:
            _err(f"wtftc: {p.message}")
        if p.case_id is not None:
            eta = "" if p.eta != p.eta else f", ETA {p.eta:.0f} s"
            _err(f"[{p.done}/{p.total}] {p.case_id}: {p.status} ({extra}; {p.elapsed:.1f} s{eta})")

    def __exit__(self, *exc):
        if self._bar is not None:
            self._bar.stop()
        return False


def _print_metrics_table(rows: list[dict]) -> None:
    from tabulate import tabulate

    cols = [
        ("case_id", "case", None), ("status", "status", None),
        ("ise_omega_g", "int e^2 [rad^2/s]", ".4g"), ("ise_beta_dot", "int beta_dot^2 [deg^2/s]", ".4g"),
        ("rms_speed_error", "rms e [rad/s]", ".3f"), ("max_overspeed_pct", "max over [%]", ".2f"),
        ("mean_power", "mean P [MW]", None), ("wall_time", "wall [s]", ".2f"),
    ]
    table_rows = []
    for r in rows:
        out = []
        for key, _, fmt in cols:
            v = r.get(key)
            if key == "mean_power" and isinstance(v, float):
                v = f"{v / 1e6:.3f}"
            elif fmt and isinstance(v, float):
                v = format(v, fmt)
            out.append(v)
        table_rows.append(out)
    typer.echo(tabulate(table_rows, headers=[c[1] for c in cols], tablefmt="simple"))


@app.command()
@_handled
def table(
    study: Annotated[str, typer.Option(help="Study name or YAML path.")] = "table1",
    partial: Annotated[
        bool, typer.Option(help="Build the table even if some cases of the study are not finished.")
    ] = False,
) -> None:
    """Rebuild the study's normalised table (paper Table I) from stored results; print it.

    Writes table1.md and table1.csv into the study's results folder. STUDY may also be
    a results folder holding a metrics.csv. A study with diagnosis errors (``diagnosis``)
    writes diagnosis_table.md and diagnosis_table.csv instead (one row per scenario).
    A study with unfinished or failed cases is refused (exit 2) unless --partial is given.
    """
    from wtftc.diagnosis_report import (
        build_diagnosis_table,
        diagnosis_labels,
        write_diagnosis_table,
    )
    from wtftc.report import build_table1, load_metrics, study_location, write_table1

    if Path(study).is_dir():  # a results folder: repair its metrics.csv before reading it
        _check_complete(Path(study), study, partial)
    loc = study_location(study)
    if not Path(study).is_dir():
        _check_complete(loc.path, study, partial)
    labels = diagnosis_labels(study)
    if labels is not None:  # a study with diagnosis errors gets one row per scenario (issue 7)
        dtab = build_diagnosis_table(load_metrics(loc.path), labels, normalize=loc.normalize)
        md, csv = write_diagnosis_table(dtab, loc.path)
        typer.echo(dtab.markdown(), nl=False)
        _err(f"wtftc: wrote {md} and {csv}")
        return
    tab = build_table1(load_metrics(loc.path), normalize=loc.normalize, secondary=loc.secondary)
    md, csv = write_table1(tab, loc.path)
    typer.echo(tab.markdown(), nl=False)
    _err(f"wtftc: wrote {md} and {csv}")


def _check_complete(folder: Path, study: str, partial: bool) -> None:
    """Refuse (exit 2) the table of an incomplete study unless ``partial``; repair a
    ``metrics.csv`` that does not equal the folder's finished cases (with a message)."""
    from wtftc.sim.sweep import folder_status, rewrite_metrics_csv

    if not (Path(folder) / "cases").is_dir():
        return  # a bare metrics.csv (no case records): nothing to check against
    st = folder_status(folder)
    if not st.csv_in_sync:
        path = rewrite_metrics_csv(folder, st.planned)
        _err(f"wtftc: {path} did not equal the {len(st.finished)} finished case(s) of the folder; rebuilt it")
    if st.complete:
        return
    n = len(st.planned)
    what = []
    if st.missing:
        what.append(f"{len(st.missing)} of {n} case(s) not finished (e.g. {', '.join(st.missing[:3])})")
    if st.failed:
        what.append(f"{len(st.failed)} failed (e.g. {', '.join(st.failed[:3])})")
    msg = f"{folder}: study incomplete: {'; '.join(what)}"
    if not partial:
        raise UsageError(f"{msg}; run `wtftc simulate --study {study}` to finish it, or "
                         "`wtftc table --partial` for a table of the finished cases")
    _err(f"wtftc: warning: {msg}; a PARTIAL table follows")


PLOT_KINDS = ("cp", "fig5", "sweep", "timeseries")


@app.command()
@_handled
def plot(
    what: Annotated[str, typer.Argument(help=f"What to plot: {', '.join(PLOT_KINDS)}.")],
    study: Annotated[str, typer.Option(help="Study name or YAML path.")] = "table1",
    out: Annotated[Path | None, typer.Option(help="Output file or folder.")] = None,
) -> None:
    """Draw a figure (Cp surface, paper Fig. 5, sweep, time series)."""
    if what not in PLOT_KINDS:
        raise ConfigError([f"plot: WHAT: unknown plot '{what}' (expected one of {', '.join(PLOT_KINDS)})"])
    if what == "cp":
        from wtftc.config import load_study
        from wtftc.plots import plot_cp_surface
        from wtftc.turbine.aero import load_surface

        turbine = load_study(study).turbine
        path = out if out is not None and out.suffix else (out or Path("results")) / "cp_surface.png"
        typer.echo(f"wrote {plot_cp_surface(load_surface(turbine.aerodynamics), turbine, path)}")
        return
    from wtftc.report import plot_study

    for path in plot_study(what, study, out=out):
        typer.echo(f"wrote {path}")


def run() -> None:  # pragma: no cover - console entry for `python -m wtftc.cli`
    """Entry point equivalent to the ``wtftc`` console script."""
    app()


if __name__ == "__main__":  # pragma: no cover
    sys.exit(app())
