"""The ``wtftc`` command line. The only module that talks to the user.

Every command is one thin function: it parses options, calls one library
function (imported lazily inside the body, so ``wtftc --help`` stays fast) and
prints the result. Errors never show a traceback (set ``WTFTC_DEBUG=1`` to see
one):

- :class:`wtftc.errors.ConfigError`: one ``file:line: key: message`` line per
  problem on stderr, exit code 2;
- a bad file or value the user gave (:class:`wtftc.errors.UsageError`, a
  missing, directory or unreadable path): one line, exit code 2;
- a missing optional dependency: one line naming it, exit code 1;
- other expected errors: one line, exit code 1.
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

from wtftc.errors import ConfigError, Interrupted, UsageError, WtftcError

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
    add_completion=True,  # --install-completion / --show-completion (bash, zsh, fish, PowerShell)
    pretty_exceptions_enable=False,
    context_settings={"help_option_names": ["-h", "--help"]},
)
config_app = typer.Typer(
    help="Inspect configurations.", no_args_is_help=True, pretty_exceptions_enable=False
)
app.add_typer(config_app, name="config")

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
    if isinstance(exc, WtftcError):
        _err(f"wtftc: {exc}")
        return exc.exit_code
    if isinstance(exc, ImportError):
        mod = exc.name or ""
        if not mod.startswith("wtftc"):
            _err(f"wtftc: missing dependency '{mod}' ({exc}); try: pip install -e '.[dask]'")
            return 1
    # a path the user gave that is missing, a folder or unreadable: a mistake in an argument (exit 2)
    if isinstance(exc, FileNotFoundError):
        _err(f"wtftc: file not found: {exc.filename or exc}")
        return 2
    if isinstance(exc, IsADirectoryError):
        _err(f"wtftc: is a directory, expected a file: {exc.filename or exc}")
        return 2
    if isinstance(exc, PermissionError):
        _err(f"wtftc: permission denied: {exc.filename or exc}")
        return 2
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


#: -1 quiet (results and errors only), 0 normal, 1 verbose (set by the global -q / -v).
_VERBOSITY = [0]


def _status(line: str, *, level: int = 0) -> None:
    """A progress/status line on stderr, unless -q (level 1 lines only with -v)."""
    if _VERBOSITY[0] >= level:
        _err(f"wtftc: {line}")


class _Waiting:
    """Progress for a wait of unknown length: a spinner with the elapsed time on a terminal,
    otherwise a start line and a heartbeat line every ``every`` seconds. Silent with -q."""

    def __init__(self, label: str, *, every: float = 10.0, delay: float | None = None):
        self.label = label
        self.every = every
        self.delay = min(2.0, every) if delay is None else delay  # off a terminal: silent for a wait this short
        self._status = None
        self._thread = None
        self._stop = None
        self._t0 = 0.0

    def __enter__(self):
        import threading
        import time

        self._t0 = time.perf_counter()
        if _VERBOSITY[0] < 0:
            return self
        if sys.stderr.isatty():
            from rich.console import Console

            self._status = Console(stderr=True).status(f"wtftc: {self.label}")
            self._status.start()
            self._stop = threading.Event()

            def tick():
                while not self._stop.wait(0.5):
                    self._status.update(f"wtftc: {self.label} ({time.perf_counter() - self._t0:.0f} s)")

        else:
            self._stop = threading.Event()

            def tick():
                # off a terminal: a line only for a wait over 2 s (a quick step prints nothing), then a
                # heartbeat every `every` seconds
                if self.delay > 0 and self._stop.wait(self.delay):
                    return
                _err(f"wtftc: {self.label}")
                while not self._stop.wait(self.every):
                    _err(f"wtftc: ... still {self.label} ({time.perf_counter() - self._t0:.0f} s)")

        self._thread = threading.Thread(target=tick, daemon=True)
        self._thread.start()
        return self

    def relabel(self, label: str) -> None:
        """Change what is being waited for (the clock keeps running)."""
        self.label = label
        if self._status is None and _VERBOSITY[0] >= 0:
            _err(f"wtftc: {label}")

    def __exit__(self, *exc):
        if self._stop is not None:
            self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=1.0)
        if self._status is not None:
            self._status.stop()
        return False


@app.callback()
def main(
    version: Annotated[
        bool,
        typer.Option("--version", callback=_version_callback, is_eager=True, help="Print the version."),
    ] = False,
    quiet: Annotated[
        bool, typer.Option("--quiet", "-q", help="Only results and errors: no progress or status lines.")
    ] = False,
    verbose: Annotated[
        bool, typer.Option("--verbose", "-v", help="More detail: a line per case even on a terminal.")
    ] = False,
) -> None:
    """Design, verify and compare fault-tolerant LPV controllers for wind turbines."""
    if quiet and verbose:
        _err("wtftc: -q/--quiet and -v/--verbose: give at most one")
        raise typer.Exit(2)
    _VERBOSITY[0] = -1 if quiet else (1 if verbose else 0)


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
        list[Path], typer.Argument(help="YAML files or config names to check (turbine, scenario, controller or study).")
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
    turbine: Annotated[
        str | None,
        typer.Option(help="Turbine name or YAML path (default: the table1 study's, sloth2010); another turbine's "
                          "controllers go to results/controllers/NAME@TURBINE.h5."),
    ] = None,
) -> None:
    """Synthesise the LPV controllers (LMIs) into results/controllers/."""
    from wtftc.commands import synthesis_names, synthesize_targets

    names = synthesis_names(controller)
    current: list[_Waiting] = []

    def step(name: str, line: str) -> None:  # a PFTC step solved: say so, keep the heartbeat
        if current:
            current[0].relabel(f"synthesize {name}: {line}; next solve")

    tb = None
    if turbine is not None:
        from wtftc.config import load_turbine

        tb = load_turbine(turbine)
    lines = synthesize_targets(names, root=Path.cwd(), force=force, progress=step, turbine=tb)
    label = f"synthesize: loading the configs ({len(names)} controller(s))"
    while True:
        # the library yields a line per step and never prints; the wait for the next line
        # (a synthesis: LMI solve(s) and the verification, tens of seconds) gets a spinner
        with _Waiting(label, every=10.0) as w:
            current[:] = [w]
            line = next(lines, None)
        if line is None:
            break
        typer.echo(line)
        name = line.split(":", 1)[0]
        if ": checking the cache" in line:
            i = names.index(name) + 1 if name in names else 0
            label = (f"synthesize {name} ({i} of {len(names)}): cache check, then (if needed) the LMI "
                     "solve(s) and the independent verification")
        else:
            label = "synthesize: next controller"


class Discretization(enum.StrEnum):
    tustin = "tustin"
    zoh = "zoh"


@app.command()
@_handled
def tune(
    controller: Annotated[
        list[str] | None,
        typer.Option(help="PI controller name(s) (type reference), comma separated; default: all of them."),
    ] = None,
    turbine: Annotated[str, typer.Option(help="Turbine name or YAML path.")] = "sloth2010",
) -> None:
    """Compute the PI gains by their tuning rule; print them and the loop margins at 7 % and 15 % (issue 14)."""
    from tabulate import tabulate

    from wtftc.commands import tuning_report

    _err("wtftc: linearising the loop at each wind and searching the gains (a few seconds)")
    for name, res in tuning_report(_split(controller), turbine, root=Path.cwd()):
        w = res.worst
        typer.echo(f"{name}: Kp = {res.kp:.4f} deg/(rad/s), Ki = {res.ki:.4f} deg/(rad/s)/s")
        typer.echo(f"  rule: {res.rule}")
        typer.echo(f"  worst at {w.air_content_pct:g} % over the rule's winds: GM {w.gain_margin_db:.2f} dB, "
                   f"PM {w.phase_margin_deg:.1f} deg ({res.binding} binds)")
        rows = [[f"{m.air_content_pct:g}", f"{m.v:g}", f"{m.kp:.3f}", f"{m.ki:.3f}", f"{m.gain_margin_db:.2f}",
                 f"{m.phase_margin_deg:.1f}", f"{m.crossover_rad_s:.2f}", "yes" if m.stable else "NO"]
                for m in res.table]
        typer.echo(tabulate(rows, headers=["air [%]", "v [m/s]", "Kp(v)", "Ki(v)", "GM [dB]", "PM [deg]",
                                           "w_c [rad/s]", "stable"], tablefmt="simple"))
        typer.echo("")


@app.command()
@_handled
def verify(
    file: Annotated[Path, typer.Argument(help="A synthesised controller file (results/controllers/NAME.h5), "
                                              "or an LPV controller name (e.g. aftc).")],
    grid: Annotated[int, typer.Option(help="Grid points per parameter, vertices included.", min=2, max=200)] = 15,
    sample_time: Annotated[
        float | None,
        typer.Option(help="Run-time sample time h [s] for the pole checks (default: the file's, stored by "
                          "wtftc synthesize from the turbine).", min=1e-6, max=10.0),
    ] = None,
    discretization: Annotated[
        Discretization | None,
        typer.Option(help="Run-time discretisation for the pole checks (default: the file's, stored by "
                          "wtftc synthesize from the config's runtime.discretization)."),
    ] = None,
    tightness: Annotated[bool, typer.Option(help="Re-solve for tightness (gamma_opt*(1 - 1e-3) infeasible).")] = True,
) -> None:
    """Independently check a synthesised controller's certificate and implementability on a dense grid.

    Exit code 0 when every check passes, 1 when any fails (the table says which).
    """
    from wtftc.commands import verify_lines

    if not file.exists() and file.suffix != ".h5" and len(file.parts) == 1:
        file = _controller_file(str(file))
    if not file.exists():
        raise FileNotFoundError(2, "No such file", str(file))
    with _VerifyProgressView(grid) as view:
        passed, lines = verify_lines(
            file, n_grid=grid, progress=view.update, sample_time=sample_time,
            discretization=discretization.value if discretization else None, tightness=tightness,
        )
    for line in lines:
        typer.echo(line)
    if not passed:
        raise typer.Exit(1)


class PFTCMethod(enum.StrEnum):
    two_step = "two_step"
    alternating = "alternating"
    sequential = "sequential"


@app.command()
@_handled
def bracket(
    controller: Annotated[str, typer.Argument(help="A passive LPV controller config (e.g. pftc).")] = "pftc",
    hi: Annotated[float, typer.Option(help="gamma_f to start the certified end from [-].", min=1e-3)] = 3.0,
    tol: Annotated[float, typer.Option(help="Stop when the ends are within this relative gap [-].",
                                       min=1e-4, max=0.5)] = 0.02,
    max_points: Annotated[int, typer.Option(help="Largest number of bisection midpoints.", min=0, max=30)] = 6,
    method: Annotated[PFTCMethod | None, typer.Option(help="BMI method (default: the config's passive.method).")]
    = None,
    iterations: Annotated[int | None, typer.Option(help="Solves after step 2 for alternating/sequential "
                                                         "(default: the config's passive.refine_iterations).",
                                                   min=0, max=100)] = None,
    out: Annotated[Path, typer.Option(help="Folder for bracket.csv, bracket.md and bracket.png.")]
    = Path("results/pftc_bracket"),
) -> None:
    """Bracket the smallest certifiable gamma_f of a PFTC: proven infeasible below, certified above.

    Each gamma_f is classified certified / infeasible / inconclusive / numerical from the solver
    statuses (docs/pftc.md, "gamma_f bracket"); numerical failures are retried with the other solver
    and with rescaling first.
    """
    from wtftc.commands import bracket_markdown, bracket_table, passive_config, pftc_plant_for
    from wtftc.lpv.pftc import bracket_gamma_f
    from wtftc.plots import plot_bracket

    cfg = passive_config(controller)  # errors before the model is built
    update = {}
    if method is not None:
        update["method"] = method.value
    if iterations is not None:
        update["refine_iterations"] = iterations
    from pydantic import ValidationError

    from wtftc.errors import UsageError

    try:
        passive = type(cfg.passive).model_validate({**cfg.passive.model_dump(), **update})
    except ValidationError as exc:
        why = "; ".join(e["msg"].removeprefix("Value error, ") for e in exc.errors())
        raise UsageError(f"--method/--iterations with {controller}'s passive block: {why}") from None
    _, plant, d_n = pftc_plant_for(controller)
    out.mkdir(parents=True, exist_ok=True)
    n_max = max_points + 2
    with _Waiting(f"bracket {controller}: robust relaxation, then up to {n_max} designs "
                  f"(method {passive.method}; about a minute each)", every=15.0) as wait:
        def progress(pt):
            wait.relabel(f"bracket {controller}: gamma_f = {pt.gamma_f:.4f}: {pt.verdict} "
                         f"(gamma_n {pt.gamma_n:.4g}, {pt.wall_time:.0f} s); next design")

        br = bracket_gamma_f(plant, cfg.lyapunov, cfg.solver, passive, hi=hi, tol=tol, max_points=max_points,
                             delta_nominal=d_n, progress=progress)
    bracket_table(br).to_csv(out / "bracket.csv", index=False)
    md = bracket_markdown(controller, br, passive.method)
    (out / "bracket.md").write_text(md)
    plot_bracket(br, out=out / "bracket", title=f"{controller}: gamma_f bracket ({passive.method})")
    typer.echo(md)
    typer.echo(f"wrote {out / 'bracket.csv'}, {out / 'bracket.md'}, {out / 'bracket.png'}")


def _controller_file(name: str) -> Path:
    """The stable file of LPV controller ``name`` (an alias: its target's) for the default study's turbine."""
    from wtftc.cache import stable_path
    from wtftc.config import (
        LPVControllerConfig,
        available,
        default_turbine,
        load_controller,
        synthesis_config,
    )

    cfg = load_controller(name)  # an unknown name: exit 2 naming the known ones
    if not isinstance(cfg, LPVControllerConfig):
        lpv = [n for n in available("controller") if isinstance(load_controller(n), LPVControllerConfig)]
        raise UsageError(f"verify: '{name}' is a {cfg.type} controller, not an LPV controller "
                         f"(expected a file or one of: {', '.join(lpv)})")
    path = stable_path(synthesis_config(cfg).name, Path.cwd(), turbine=default_turbine())
    if not path.exists():
        raise UsageError(f"verify: no synthesised controller '{name}' at {path}; "
                         f"run `wtftc synthesize --controller {name}` first")
    return path


class _VerifyProgressView:
    """Progress of ``verify``: a rich bar on a terminal, a log line every 10 % otherwise."""

    def __init__(self, n_grid: int):
        self.tty = sys.stderr.isatty()
        self._bar = None
        self._task = None
        self._next = 0.0

    def __enter__(self):
        if self.tty:
            from rich.console import Console
            from rich.progress import (
                BarColumn,
                MofNCompleteColumn,
                Progress,
                TextColumn,
                TimeElapsedColumn,
            )

            self._bar = Progress(
                TextColumn("[bold]verify"), TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                TimeElapsedColumn(), console=Console(stderr=True), transient=True,
            )
            self._bar.start()
        return self

    def update(self, stage: str, done: int, total: int) -> None:
        what = {"grid": "grid points (stability, H-inf, LMIs, poles)",
                "tightness": "tightness re-solve"}.get(stage, stage)
        if self._bar is not None:
            if self._task is None or self._bar.tasks[self._task].description != what:
                self._task = self._bar.add_task(what, total=total)
            self._bar.update(self._task, completed=done)
            return
        if stage == "tightness":
            _err(f"wtftc: verify: {what} {'started' if done == 0 else 'done'}")
        elif done >= self._next * total or done == total:
            _err(f"wtftc: verify: {done}/{total} {what}")
            self._next += 0.1

    def __exit__(self, *exc):
        if self._bar is not None:
            self._bar.stop()
        return False


# --------------------------------------------------------------------------- simulation (issues 4, 8)


class Executor(enum.StrEnum):
    local = "local"
    dask = "dask"


@app.command()
@_handled
def simulate(
    study: Annotated[
        list[str] | None,
        typer.Option(help="Study name(s) or YAML path(s) (e.g. table1), comma separated or repeated: "
                          "several run one after the other in one worker pool."),
    ] = None,
    scenario: Annotated[
        list[str] | None, typer.Option(help="Scenario name(s), comma separated or repeated.")
    ] = None,
    controller: Annotated[
        list[str] | None, typer.Option(help="Controller name(s), comma separated or repeated.")
    ] = None,
    duration: Annotated[
        float | None, typer.Option(help="Simulated time \\[s]; overrides the scenario/study.", min=0.0)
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
    reuse: Annotated[
        bool, typer.Option(help="Take a case that another study's folder beside --out holds with the same "
                                "config hash (same inputs and model code) instead of running it again.")
    ] = True,
) -> None:
    """Simulate controllers x scenarios (a study, or the given names) and store the results.

    Defaults come from the study (table1). With --scenario/--controller/--duration/--seeds
    and no --study or --out, results go to results/simulate. Finished cases are kept:
    re-running skips them (and re-runs stale or corrupt ones). A case that another study
    already ran with the same config hash (results/table1_seeds holds table1's cases) is
    copied from that folder, its HDF5 marked reused_from; --no-reuse runs it again.
    """
    from wtftc.sim.executors import capped_jobs, make_executor
    from wtftc.sim.sweep import check_resources, plan_from_config, run_sweep

    if executor == Executor.dask and not scheduler:
        raise ConfigError(["--scheduler: --executor dask needs a scheduler address (tcp://HOST:PORT)"])
    empty = [f"--{k}: no names given (got {v!r}; expected names, comma separated)"
             for k, v in (("study", study), ("scenario", scenario), ("controller", controller))
             if v is not None and _split(v) is None]
    if empty:  # an empty list must not silently mean "the study's defaults"
        raise ConfigError(empty)
    studies = _split(study) or [None]
    if len(studies) > 1:
        given = [f"--{k}" for k, v in (("scenario", scenario), ("controller", controller), ("duration", duration),
                                       ("seeds", seeds), ("out", out)) if v is not None]
        bad = [f"{k}: overrides one study (got {len(studies)} studies: {', '.join(studies)}); "
               "run that study on its own to override it" for k in given]
        bad += [f"--study: '{s}' is named more than once (expected each study once)"
                for s in sorted({s for s in studies if studies.count(s) > 1})]
        if bad:
            raise ConfigError(bad)
    from wtftc._store import deferred_writes

    with deferred_writes():  # the stored tunings, gains and estimators: written only if the run is accepted
        with _Waiting("planning: loading the configs and building the controllers (an LPV controller "
                      "missing from the cache is synthesised first: about a minute for an AFTC, one to three "
                      "minutes for a PFTC)"):
            plans = [plan_from_config(
                study=name, scenarios=_split(scenario), controllers=_split(controller),
                duration=duration, seeds=seeds, out=out, root=Path.cwd(),
            ) for name in studies]
        folders: dict[Path, str] = {}
        clash = []
        for plan in plans:  # two studies into one folder: the second would be refused after the first ran
            key = plan.out_dir.resolve()
            if key in folders:
                clash.append(f"--study: '{plan.study}' and '{folders[key]}' both write {plan.out_dir} "
                             "(their output_dir); run them one at a time with --out")
            folders.setdefault(key, plan.study)
        if clash:
            raise ConfigError(clash)
        n_jobs = jobs
        if executor == Executor.local:
            n_jobs, why = capped_jobs(jobs, max(len(p.cases) for p in plans))
            if why:
                _err(f"wtftc: {why}")
        for plan in plans:
            check_resources(plan, n_jobs or 1)  # before any worker starts
        if executor == Executor.dask:
            from wtftc.sim.executors import check_scheduler_address

            check_scheduler_address(scheduler)
    if executor == Executor.dask:
        _err(f"wtftc: connecting to the Dask scheduler {scheduler} (up to 30 s)")
    ex = make_executor(executor.value, jobs=n_jobs, scheduler=scheduler)
    failed = []
    try:
        for plan in plans:  # one pool for every study: its workers start and load the kernels once
            _status(f"{len(plan.cases)} case(s) -> {plan.out_dir} ({ex.name}, {ex.jobs} worker(s))")
            with _SweepProgressView(len(plan.cases), jobs=ex.jobs) as view:
                summary = run_sweep(plan, ex, progress=view.update, reuse=reuse)
            _print_metrics_table(summary.rows)
            typer.echo(
                f"{summary.ran} run, " + (f"{summary.reused} reused, " if summary.reused else "")
                + f"{summary.skipped} already done, {summary.diverged} diverged, "
                f"{summary.failed} failed in {summary.wall_time:.1f} s -> {summary.metrics_csv}"
            )
            failed += [r for r in summary.rows if r.get("status") == "failed"]
    except BaseException:
        getattr(ex, "abort", ex.close)()  # an interrupt never waits for the cases in flight
        raise
    ex.close()
    if failed:
        bad = [f"{r.get('study')}/{r['case_id']}" if len(plans) > 1 else r["case_id"] for r in failed]
        raise WtftcError(f"{len(bad)} case(s) failed ({', '.join(bad[:5])}{', ...' if len(bad) > 5 else ''}): "
                         f"{failed[0].get('reason')}")


class _SweepProgressView:
    """Renders sweep progress: a rich bar on a terminal, plain log lines otherwise.

    Until the first case arrives (the workers start and load, or compile, the
    numba kernels: minutes on a loaded machine or in a fresh install) it says
    so: in the bar's status field on a terminal, else a heartbeat line every 10 s.
    With -q nothing is shown; with -v a line per case also on a terminal.
    """

    _FIRST = "starting the worker(s): loading the compiled kernels (compiling them on a first run)"

    def __init__(self, total: int, *, jobs: int = 1):
        self.total = total
        self.jobs = jobs
        self.quiet = _VERBOSITY[0] < 0
        self.tty = sys.stderr.isatty() and not self.quiet
        self._bar = None
        self._task = None
        self._first = None  # _Waiting until the first case (off a terminal)
        self._seen_case = False

    def __enter__(self):
        if self.tty:
            from rich.console import Console
            from rich.progress import (
                BarColumn,
                MofNCompleteColumn,
                Progress,
                SpinnerColumn,
                TextColumn,
                TimeElapsedColumn,
                TimeRemainingColumn,
            )

            self._bar = Progress(
                SpinnerColumn(), TextColumn("[bold]simulate"), BarColumn(), MofNCompleteColumn(),
                TimeElapsedColumn(), TextColumn("ETA"), TimeRemainingColumn(),
                TextColumn("{task.fields[extra]}"), console=Console(stderr=True), transient=False,
            )
            self._bar.start()
            self._task = self._bar.add_task("cases", total=self.total, extra=self._FIRST)
        elif not self.quiet:
            self._first = _Waiting(self._FIRST, every=10.0, delay=0.0).__enter__()
        return self

    def _first_case_done(self) -> None:
        if not self._seen_case:
            self._seen_case = True
            if self._first is not None:
                self._first.__exit__(None, None, None)
                self._first = None

    def update(self, p) -> None:
        _raise_pending()
        if p.case_id is not None and p.status != "skipped":
            self._first_case_done()
        if self.quiet:
            return
        extra = f"failed {p.failed}, diverged {p.diverged}"
        if self._bar is not None:
            if p.message:
                self._bar.console.print(f"wtftc: {p.message}")
            if _VERBOSITY[0] > 0 and p.case_id is not None:
                self._bar.console.print(f"[{p.done}/{p.total}] {p.case_id}: {p.status}", markup=False)
            self._bar.update(self._task, completed=p.done,
                             extra=extra if self._seen_case or p.done >= p.total else self._FIRST)
            return
        if p.message:
            _err(f"wtftc: {p.message}")
        if p.case_id is not None:
            eta = "" if p.eta != p.eta else f", ETA {p.eta:.0f} s"
            _err(f"[{p.done}/{p.total}] {p.case_id}: {p.status} ({extra}; {p.elapsed:.1f} s{eta})")

    def __exit__(self, *exc):
        self._first_case_done()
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


def _gamma_table(study: str, folder: Path) -> None:
    import json

    import h5py

    from wtftc.cache import stable_path
    from wtftc.config import load_controller, load_study
    from wtftc.report import gamma_metrics_markdown, gamma_metrics_table, load_metrics

    df = load_metrics(folder)
    turbine = load_study(study).turbine if not Path(study).is_dir() else None
    gammas = {}
    for name in dict.fromkeys(df["controller"]):
        cfg = load_controller(name)
        if getattr(cfg, "type", None) != "lpv":
            continue
        base = cfg.synthesis_of or name
        path = stable_path(base, Path.cwd(), turbine)
        if not path.exists():
            raise FileNotFoundError(2, f"no synthesised controller for '{name}' (run wtftc synthesize)", str(path))
        with h5py.File(path, "r") as f:
            g = float(f.attrs["gamma"])
            gf = float(f.attrs["gamma_f"]) if "gamma_f" in f.attrs else g
            rec = json.loads(f.attrs["pftc"]) if "pftc" in f.attrs else {}
        gammas[name] = {"gamma_n": g, "gamma_f": gf, "method": rec.get("method", "convex (AFTC)")}
    tab = gamma_metrics_table(df, gammas)
    tab.to_csv(folder / "gamma_table.csv", index=False)
    md = gamma_metrics_markdown(tab)
    (folder / "gamma_table.md").write_text(md)
    typer.echo(md)
    _err(f"wtftc: wrote {folder / 'gamma_table.md'} and {folder / 'gamma_table.csv'}")


@app.command()
@_handled
def table(
    study: Annotated[str, typer.Option(help="Study name or YAML path.")] = "table1",
    partial: Annotated[
        bool, typer.Option(help="Build the table even if some cases of the study are not finished.")
    ] = False,
    gamma: Annotated[
        bool, typer.Option(help="Also the certified gamma_n / gamma_f of each LPV controller next to its "
                                "absolute metrics (mean +- 95 % CI): gamma_table.md/.csv (issue 12).")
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
    if gamma:
        _gamma_table(study, loc.path)
    labels = diagnosis_labels(study)
    if labels is not None:  # a study with diagnosis errors gets one row per scenario (issue 7)
        dtab = build_diagnosis_table(load_metrics(loc.path), labels, normalize=loc.normalize)
        md, csv = write_diagnosis_table(dtab, loc.path)
        typer.echo(dtab.markdown(), nl=False)
        _err(f"wtftc: wrote {md} and {csv}")
        return
    tab = build_table1(load_metrics(loc.path), normalize=loc.normalize, secondary=loc.secondary)
    from wtftc.report import pi_notes

    tab.notes.extend(pi_notes(loc.path, tab))  # issue 14: the PIs' gains, margins and claim 3
    md, csv = write_table1(tab, loc.path)
    typer.echo(tab.markdown(), nl=False)
    _err(f"wtftc: wrote {md} and {csv}")
    _below_rated_table(study, loc)


def _below_rated_table(study: str, loc) -> None:
    """Issue 14: the share of each metric from below-rated time; prints it, writes below_rated.md."""
    from wtftc.below_rated import share_table, shares_markdown
    from wtftc.config import load_study
    from wtftc.report import study_location  # noqa: F401 - same location as the table
    from wtftc.sim.runner import _atomic_write
    from wtftc.turbine.aero import load_surface

    try:
        turbine = load_study(study).turbine
    except (ConfigError, FileNotFoundError):  # a bare results folder: its recorded turbine
        import h5py

        from wtftc.params import Turbine

        files = sorted((loc.path / "cases").glob("*.h5"))
        if not files:
            return
        with h5py.File(files[0], "r") as f:
            turbine = Turbine.model_validate_json(f.attrs["turbine_json"])
    from wtftc.control.pi_tuning import tuning_cache_dir

    rows = share_table(loc.path, turbine, load_surface(turbine.aerodynamics), loc.normalize,
                       cache_dir=tuning_cache_dir(Path.cwd()))
    if not rows:
        return
    md = shares_markdown(rows, loc.normalize)
    typer.echo("")
    typer.echo(md, nl=False)
    out = loc.path / "below_rated.md"
    _atomic_write(out, md.encode())
    _err(f"wtftc: wrote {out}")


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


PLOT_KINDS = ("cp", "fig5", "sweep", "timeseries", "sigma", "margins", "bode")
_LINEAR_KINDS = ("sigma", "margins", "bode")


@app.command()
@_handled
def plot(
    what: Annotated[str, typer.Argument(help=f"What to plot: {', '.join(PLOT_KINDS)}.")],
    study: Annotated[str, typer.Option(help="Study name or YAML path (its results; for sigma/margins/bode: "
                                            "its turbine).")] = "table1",
    out: Annotated[Path | None, typer.Option(help="Output file or folder.")] = None,
    controller: Annotated[
        list[str] | None,
        typer.Option(help="sigma, margins, bode: controller name(s), comma separated (default: sigma: the "
                          "synthesised LPV controllers; margins, bode: every controller config)."),
    ] = None,
    wind: Annotated[float, typer.Option(help="bode: wind speed of the operating point \\[m/s].")] = 20.0,
    grid: Annotated[int, typer.Option(help="sigma: grid points per scheduling parameter.", min=2)] = 5,
) -> None:
    """Draw a figure: Cp surface, paper Fig. 5, sweep, time series, or a linear analysis.

    sigma: the closed-loop largest singular value against frequency over the
    scheduling grid, gamma as a line. margins: gain and phase margins of the
    pitch loop against wind speed at 7 % and 15 % air, every controller (the
    PIs included; the table is written next to the figure as CSV). bode: the
    loop gain at one wind speed. Linear figures go to results/analysis/.
    """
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
    if what in _LINEAR_KINDS:
        for path in _plot_linear(what, study, out, _split(controller), wind, grid):
            typer.echo(f"wrote {path}")
        return
    from wtftc.report import plot_study

    for path in plot_study(what, study, out=out):
        typer.echo(f"wrote {path}")


def _plot_linear(what: str, study: str, out: Path | None, names: list[str] | None, wind: float,
                 n_grid: int) -> list[Path]:
    """sigma / margins / bode (wtftc.analysis), with a status line per controller."""
    import numpy as np

    from wtftc.analysis import (
        analysis_controllers,
        loop_frequency_response,
        margins_table,
        sigma_grid,
    )
    from wtftc.config import load_study
    from wtftc.plots import plot_bode, plot_margins, plot_sigma

    base = out if out is not None and out.suffix else (out or Path("results") / "analysis") / what
    turbine = load_study(study).turbine
    skipped: list[str] = []
    entries = analysis_controllers(names, root=Path.cwd(), skipped=skipped, turbine=turbine)
    if skipped:
        _status(f"{what}: left out (not synthesised; run wtftc synthesize): {', '.join(skipped)}")
    opaque = [e["name"] for e in entries if e["type"] == "rosco"]
    if opaque:
        _status(f"{what}: left out (a compiled controller has no linear model): {', '.join(opaque)}")
        entries = [e for e in entries if e["type"] != "rosco"]
    if what == "sigma":
        entries = [e for e in entries if e["type"] == "lpv"]
        if not entries:
            raise WtftcError("sigma needs synthesised LPV controllers (--controller aftc,pftc; "
                             "run wtftc synthesize first)")
        omega = np.logspace(-3, 3, 400)
        grids = {}
        for e in entries:
            with _Waiting(f"sigma: {e['name']}, {n_grid}^{len(e['controller'].parameters)} grid points"):
                grids[e["name"]] = sigma_grid(e["controller"], omega, n_grid=n_grid)
            g = grids[e["name"]]
            _status(f"sigma: {e['name']}: peak {g['peak'].max():.4g} <= gamma {g['gamma'].max():.4g}: "
                    f"{'yes' if g['peak'].max() <= g['gamma'].max() * (1 + 1e-6) else 'NO'}")
        return plot_sigma(grids, out=base)
    if what == "margins":
        with _Waiting(f"margins: {len(entries)} controller(s) x 2 air contents x 15 wind speeds"):
            df = margins_table(entries, turbine)
        paths = plot_margins(df, out=base)
        csv = paths[0].with_suffix(".csv")
        df.to_csv(csv, index=False, float_format="%.6g")
        return [*paths, csv]
    omega = np.logspace(-2, 2.5, 500)
    with _Waiting(f"bode: {len(entries)} controller(s) at v = {wind:g} m/s"):
        resp = {e["name"]: {a: loop_frequency_response(e, turbine, wind, a, omega) for a in (7.0, 15.0)}
                for e in entries}
    return plot_bode(resp, omega, v=wind, out=base)


def run() -> None:  # pragma: no cover - console entry for `python -m wtftc.cli`
    """Entry point equivalent to the ``wtftc`` console script."""
    app()


if __name__ == "__main__":  # pragma: no cover
    sys.exit(app())
