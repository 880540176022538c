"""The Bladed-style DISCON interface (``avrSWAP``) to a compiled controller library.

A Bladed-style controller is one C function::

    void DISCON(float *avrSWAP, int *aviFAIL, char *accINFILE, char *avcOUTNAME, char *avcMSG)

called once per control sample. ``avrSWAP`` is a float32 array that carries
the measurements in and the demands out; its record numbers are 1-based in
the Bladed documentation and in ROSCO's Fortran (``avrSWAP(20)`` is the
generator speed). The constants ``SW_*`` below are the 0-based numpy indices
(``SW_GEN_SPEED = 19`` is record 20), with the record number in the comment.
The layout is ROSCO 2.10.6's ``ReadAvrSWAP`` (``rosco/controller/src/
ReadSetParameters.f90``, records read) and ``Controllers.f90`` (records 42-47
written); the conventions of the call (float32 array, record 49-51 the buffer
sizes, record 61 the blade count, record 1 = 0 on the first call) follow
ROSCO's own Python wrapper ``rosco/toolbox/control_interface.py``
(``ControllerInterface.init_discon`` / ``call_discon``).

ROSCO keeps its state in Fortran ``SAVE`` variables: one loaded library is
one controller, and a second first call (record 1 = 0) in the same loaded
library fails ("This ROSCO dynamic library has already been loaded"). So
every run opens a :class:`DisconSession`: a private copy of the library in a
temporary folder, loaded under its own path (``dlopen`` of a new path gives
new globals even in a reused worker process), closed and deleted after the
run. Runs are thereby independent whatever process or pool runs them.

The library is called from the numba kernel through :func:`call_discon`, an
intrinsic that calls a C function pointer held as an integer address (the
address lives in the controller's float64 parameter vector; user-space
addresses are below 2**47, exact in float64). So the kernel stays cached
(``cache=True``): the address is run-time data, never a compile-time
constant.

References
----------
.. [1] ROSCO 2.10.6, NREL, https://github.com/NREL/ROSCO (Apache-2.0):
   ``rosco/controller/src/ReadSetParameters.f90``, ``DISCON.F90``,
   ``rosco/toolbox/control_interface.py``.
.. [2] GH Bladed User Manual, Appendix A, "external controller interface".
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import re
import shutil
import sys
import tempfile
import threading
from dataclasses import dataclass, field
from pathlib import Path

import numba as nb
import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic

from wtftc import _jit  # noqa: F401  (numba cache location)
from wtftc.errors import UsageError, WtftcError

__all__ = [
    "RoscoMissing",
    "DisconError",
    "DisconSession",
    "DisconFile",
    "read_discon_in",
    "find_rosco",
    "call_discon",
    "swap_array",
    "INSTALL_HINT",
]

# --- avrSWAP records (0-based index; the 1-based Bladed record number in the comment)
SW_STATUS = 0  # (1) iStatus: 0 first call, 1 later calls, -1 last call
SW_TIME = 1  # (2) current time [s]
SW_DT = 2  # (3) communication interval [s]
SW_PITCH1 = 3  # (4) measured blade 1 pitch [rad]
SW_PITCH_ACT = 9  # (10) pitch actuator type requested: 0 = angle (ROSCO requires 0)
SW_MECH_POWER = 13  # (14) measured shaft (mechanical generator) power [W]
SW_ELEC_POWER = 14  # (15) measured electrical power [W]
SW_GEN_SPEED = 19  # (20) measured generator speed [rad/s]
SW_ROT_SPEED = 20  # (21) measured rotor speed [rad/s]
SW_GEN_TORQUE = 22  # (23) measured generator torque [N m]
SW_HUB_WIND = 26  # (27) hub-height horizontal wind speed [m/s]
SW_PITCH_CTRL = 27  # (28) pitch control: 0 = collective, 1 = individual
SW_PITCH2 = 32  # (33) measured blade 2 pitch [rad]
SW_PITCH3 = 33  # (34) measured blade 3 pitch [rad]
SW_PITCH_DEM1 = 41  # (42) demanded pitch, blade 1 [rad] (out)
SW_PITCH_DEM2 = 42  # (43) blade 2 [rad] (out)
SW_PITCH_DEM3 = 43  # (44) blade 3 [rad] (out)
SW_PITCH_DEM_COLL = 44  # (45) demanded collective pitch [rad] (out)
SW_TORQUE_DEM = 46  # (47) demanded generator torque [N m] (out)
SW_MSG_SIZE = 48  # (49) size of avcMSG [chars]
SW_INFILE_SIZE = 49  # (50) size of accINFILE [chars, with the NUL]
SW_OUTNAME_SIZE = 50  # (51) size of avcOUTNAME [chars, with the NUL]
SW_N_BLADES = 60  # (61) number of blades
#: avrSWAP length. ROSCO reads records up to 1018 with Ext_Interface = 1 (the shipped
#: NREL-5MW DISCON.IN sets it: OpenFAST 3.5's extended interface), so 500 (the toolbox
#: wrapper's default) would let it read past the array.
N_SWAP = 2000
MSG_SIZE = 1024

INSTALL_HINT = "pip install --no-deps rosco==2.10.6 (the wheel's own Python requirements pull in wisdem; wtftc needs none of them)"


class RoscoMissing(UsageError):
    """The rosco wheel, its library or its data file is not installed (exit 2, says how to install)."""


class DisconError(WtftcError):
    """The controller library reported an error (aviFAIL < 0), with its message."""

    exit_code = 2


# --------------------------------------------------------------------------- numba side


@intrinsic
def _voidptr(typingctx, addr):
    """An integer address as a ``void*`` (for :func:`numba.carray`)."""
    sig = types.voidptr(types.uint64)

    def codegen(context, builder, signature, args):
        return builder.inttoptr(args[0], ir.IntType(8).as_pointer())

    return sig, codegen


@intrinsic
def _call5(typingctx, fn, a, b, c, d, e):
    """Call ``void fn(void*, void*, void*, void*, void*)`` at address ``fn`` (all uint64)."""
    sig = types.void(types.uint64, types.uint64, types.uint64, types.uint64, types.uint64, types.uint64)

    def codegen(context, builder, signature, args):
        i8p = ir.IntType(8).as_pointer()
        fnty = ir.FunctionType(ir.VoidType(), [i8p] * 5)
        f = builder.inttoptr(args[0], fnty.as_pointer())
        builder.call(f, [builder.inttoptr(x, i8p) for x in args[1:]])
        return context.get_dummy_value()

    return sig, codegen


@nb.njit(cache=True)
def swap_array(addr, n):
    """The float32 avrSWAP array of ``n`` records at address ``addr`` (a view, no copy)."""
    return nb.carray(_voidptr(np.uint64(addr)), (n,), np.float32)


@nb.njit(cache=True)
def int32_at(addr):
    """The int32 at address ``addr`` (aviFAIL)."""
    return nb.carray(_voidptr(np.uint64(addr)), (1,), np.int32)[0]


@nb.njit(cache=True)
def call_discon(fn, swap, fail, infile, outname, msg):
    """Call DISCON(avrSWAP, aviFAIL, accINFILE, avcOUTNAME, avcMSG); every argument an address."""
    _call5(np.uint64(fn), np.uint64(swap), np.uint64(fail), np.uint64(infile), np.uint64(outname), np.uint64(msg))


# --------------------------------------------------------------------------- the wheel


@dataclass(frozen=True)
class RoscoInstall:
    """Where the installed rosco wheel keeps what wtftc uses."""

    version: str
    library: Path  # rosco/lib/libdiscon.so
    libs_dir: Path | None  # rosco.libs (the wheel's bundled libgfortran)
    example_dir: Path  # Examples/Test_Cases/NREL-5MW


def find_rosco() -> RoscoInstall:
    """The installed rosco wheel; :class:`RoscoMissing` (how to install it) if absent."""
    from importlib import metadata

    try:
        dist = metadata.distribution("rosco")
    except metadata.PackageNotFoundError:
        raise RoscoMissing(f"controller type 'rosco' needs the rosco wheel, which is not installed: {INSTALL_HINT}") from None
    base = Path(str(dist.locate_file("")))
    lib = base / "rosco" / "lib" / "libdiscon.so"
    libs = base / "rosco.libs"
    return RoscoInstall(version=dist.version, library=lib, libs_dir=libs if libs.is_dir() else None,
                        example_dir=base / "Examples" / "Test_Cases" / "NREL-5MW")


# --------------------------------------------------------------------------- DISCON.IN


@dataclass(frozen=True)
class DisconFile:
    """What wtftc reads from a DISCON.IN (ROSCO parameter file); the file itself goes to ROSCO."""

    path: Path
    text: str
    values: dict[str, str] = field(repr=False)

    def get(self, key: str) -> str:
        """The raw value (everything before the ``!``) of ``key``; KeyError if absent."""
        return self.values[key]

    def floats(self, key: str) -> np.ndarray:
        """A numeric record as a float array."""
        return np.array([float(x) for x in self.values[key].split()])

    def perf_file(self) -> Path:
        """``PerfFileName`` resolved as ROSCO does: relative to the DISCON.IN's folder."""
        name = self.values.get("PerfFileName", "").strip().strip('"')
        p = Path(name)
        return p if p.is_absolute() else (self.path.parent / p)


_LINE = re.compile(r"^\s*(?P<value>[^!]*?)\s*!\s*(?P<key>[A-Za-z_][A-Za-z0-9_]*)")


def read_discon_in(path: Path) -> DisconFile:
    """Parse a DISCON.IN: one ``value ! Key - description`` record per line."""
    p = Path(path)
    try:
        text = p.read_text()
    except OSError as exc:
        raise UsageError(f"DISCON.IN: cannot read {p} ({exc.strerror or exc}; expected a ROSCO parameter file)") from None
    vals: dict[str, str] = {}
    for line in text.splitlines():
        m = _LINE.match(line)
        if m and m.group("value"):
            vals.setdefault(m.group("key"), m.group("value"))
    for key in ("PC_GS_angles", "WE_Mode", "LoggingLevel"):
        if key not in vals:
            raise UsageError(f"DISCON.IN: {p} has no {key} record (expected a ROSCO 2.x parameter file)")
    return DisconFile(path=p.resolve(), text=text, values=vals)


def _run_copy(src: DisconFile, logging_level: int | None) -> str:
    """The DISCON.IN text for a run folder: PerfFileName absolute, LoggingLevel overridden if asked."""
    perf = src.perf_file().resolve()
    out = []
    for line in src.text.splitlines():
        m = _LINE.match(line)
        key = m.group("key") if m else None
        if key == "PerfFileName":
            line = f'"{perf}"      ! PerfFileName      - (resolved by wtftc against {src.path.parent})'
        elif key == "LoggingLevel" and logging_level is not None:
            line = f"{logging_level}                   ! LoggingLevel  - (set by wtftc: controller.logging_level)"
        out.append(line)
    return "\n".join(out) + "\n"


# --------------------------------------------------------------------------- one run


_LOADED_DEPS: set[Path] = set()
#: One open session per process at a time: file descriptor 1 is process-wide, so two sessions in
#: two threads (a threaded Dask worker) would swap each other's logs. Processes run in parallel.
_SESSION_LOCK = threading.RLock()  # re-entrant: nested sessions in one thread nest their redirects


def _load_deps(libs_dir: Path | None) -> None:
    """Load the wheel's bundled runtime (libgfortran, ...) once, globally.

    The wheel's libdiscon.so finds them by RPATH ``$ORIGIN/../../rosco.libs``,
    which a copy elsewhere no longer matches; once loaded, the dynamic linker
    resolves them by soname. ``GFORTRAN_UNBUFFERED_PRECONNECTED`` makes
    ROSCO's Fortran ``WRITE(*,*)`` unbuffered, so :class:`DisconSession` can
    route it (the start-up banner, warnings) to its log instead of the user's
    terminal at exit.
    """
    os.environ.setdefault("GFORTRAN_UNBUFFERED_PRECONNECTED", "y")
    if libs_dir is None or libs_dir in _LOADED_DEPS:
        return
    names = sorted(p for p in libs_dir.iterdir() if ".so" in p.name)
    pending = list(names)
    for _ in range(len(names) + 1):  # dependency order unknown: retry until all load
        left = []
        for p in pending:
            try:
                ctypes.CDLL(str(p), mode=ctypes.RTLD_GLOBAL)
            except OSError:
                left.append(p)
        if not left:
            break
        pending = left
    _LOADED_DEPS.add(libs_dir)


@contextlib.contextmanager
def _stdout_to(path: Path):
    """Route file descriptor 1 (the Fortran runtime writes there) to ``path`` for a while."""
    sys.stdout.flush()
    saved = os.dup(1)
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
    try:
        os.dup2(fd, 1)
        yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)
        os.close(fd)


class DisconSession:
    """One controller instance: a private copy of the library, its buffers and run folder.

    Use as a context manager. :meth:`start` makes the first call (record 1 =
    0: ROSCO reads the DISCON.IN and the performance file), :attr:`addresses`
    feeds the kernel, :meth:`finish` makes the last call (record 1 = -1) and
    the exit unloads and deletes the copy. While it is open, file descriptor
    1 goes to the session's log (the library never prints: ROSCO's
    ``WRITE(*,*)`` banner and warnings end in :attr:`output_text`).

    Parameters
    ----------
    library : Path
        The compiled controller (``libdiscon.so``).
    discon_in : DisconFile
        Its parameter file.
    logging_level : int or None
        Overrides the file's ``LoggingLevel`` (None: keep it). Debug files go
        to the session's temporary folder and are deleted with it.
    libs_dir : Path or None
        Folder of the library's bundled runtime (the wheel's ``rosco.libs``).
    """

    def __init__(self, library: Path, discon_in: DisconFile, *, logging_level: int | None = 0,
                 libs_dir: Path | None = None):
        self.library = Path(library)
        self.discon_in = discon_in
        self.logging_level = logging_level
        self.libs_dir = libs_dir
        self.dir: Path | None = None
        self._cdll = None
        self.swap = np.zeros(N_SWAP, np.float32)
        self.fail = np.zeros(1, np.int32)
        self.msg = np.zeros(MSG_SIZE, np.uint8)
        self.infile = np.zeros(1, np.uint8)
        self.outname = np.zeros(1, np.uint8)
        self.fn = 0
        self.log: Path | None = None
        self.output_text = ""
        self._locked = False
        self._redirect: contextlib.ExitStack | None = None

    def __enter__(self) -> DisconSession:
        if not self.library.is_file():
            raise RoscoMissing(f"controller library not found: {self.library} ({INSTALL_HINT}, or give "
                               "controller.library)")
        perf = self.discon_in.perf_file()
        if self.discon_in.get("WE_Mode").strip() != "0" and not perf.is_file():
            raise UsageError(f"DISCON.IN {self.discon_in.path}: PerfFileName {perf} not found (ROSCO reads it "
                             "relative to the DISCON.IN's folder)")
        _SESSION_LOCK.acquire()
        self._locked = True
        try:
            self.dir = Path(tempfile.mkdtemp(prefix="wtftc-discon-"))
            _load_deps(self.libs_dir)
            copy = self.dir / f"libdiscon-{os.getpid()}-{id(self):x}.so"
            shutil.copyfile(self.library, copy)
            (self.dir / "DISCON.IN").write_text(_run_copy(self.discon_in, self.logging_level))
            self._cdll = ctypes.CDLL(str(copy), mode=ctypes.RTLD_LOCAL)
            self.fn = ctypes.cast(self._cdll.DISCON, ctypes.c_void_p).value
        except BaseException:
            self._cleanup()
            raise
        self.infile = np.frombuffer(str(self.dir / "DISCON.IN").encode() + b"\0", np.uint8).copy()
        self.outname = np.frombuffer(str(self.dir / "run").encode() + b"\0", np.uint8).copy()
        self.log = self.dir / "stdout.log"
        # ROSCO writes its banner and warnings (also mid-run) to stdout: into the log while the session is open
        self._redirect = contextlib.ExitStack()
        self._redirect.enter_context(_stdout_to(self.log))
        s = self.swap
        s[SW_MSG_SIZE] = self.msg.size
        s[SW_INFILE_SIZE] = self.infile.size
        s[SW_OUTNAME_SIZE] = self.outname.size
        s[SW_N_BLADES] = 3
        s[SW_PITCH_ACT] = 0  # pitch angle actuator
        s[SW_PITCH_CTRL] = 0  # collective pitch
        return self

    def __exit__(self, *exc) -> None:
        try:
            if self.fn and exc[0] is None and self.fail[0] >= 0:  # a failed instance gets no last call
                self.finish()
        finally:
            self._cleanup()

    @property
    def addresses(self) -> tuple[int, int, int, int, int, int]:
        """(DISCON, avrSWAP, aviFAIL, accINFILE, avcOUTNAME, avcMSG) addresses for :func:`call_discon`."""
        return (self.fn, self.swap.ctypes.data, self.fail.ctypes.data, self.infile.ctypes.data,
                self.outname.ctypes.data, self.msg.ctypes.data)

    def message(self) -> str:
        """avcMSG as text."""
        return bytes(self.msg).split(b"\0", 1)[0].decode(errors="replace").strip()

    def output(self) -> str:
        """What the library wrote to stdout so far (ROSCO's banner and warnings); after the exit: all of it."""
        if self.log is None or self.dir is None:
            return self.output_text
        try:
            return self.log.read_text(errors="replace") if self.log else ""
        except OSError:
            return ""

    def call(self, status: int) -> None:
        """One call with record 1 = ``status``, stdout to the session log; DisconError on aviFAIL < 0."""
        self.swap[SW_STATUS] = status
        call_discon(*self.addresses)
        if self.fail[0] < 0:
            raise DisconError(f"{self.library.name} (DISCON.IN {self.discon_in.path}) failed at t = "
                              f"{float(self.swap[SW_TIME]):g} s: {self.message() or '(no message)'}")

    def start(self, t: float, dt: float, measurements: dict[int, float]) -> None:
        """The first call (record 1 = 0) with the measurements ``{SW_index: value}``."""
        self.swap[SW_TIME] = t
        self.swap[SW_DT] = dt
        for i, v in measurements.items():
            self.swap[i] = v
        self.call(0)
        self.swap[SW_STATUS] = 1

    def finish(self) -> None:
        """The last call (record 1 = -1): ROSCO closes its files."""
        self.call(-1)

    def _cleanup(self) -> None:
        if self._redirect is not None:
            self._redirect.close()
            self._redirect = None
            self.output_text = self.output()
        if self._cdll is not None:
            handle = self._cdll._handle
            self._cdll = None
            self.fn = 0
            with contextlib.suppress(Exception):
                libc = ctypes.CDLL(None)
                libc.dlclose.argtypes = [ctypes.c_void_p]
                libc.dlclose(handle)
        if self.dir is not None:
            shutil.rmtree(self.dir, ignore_errors=True)
            self.dir = None
        if self._locked:
            self._locked = False
            _SESSION_LOCK.release()
