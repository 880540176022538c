"""Reliability (issue 15): signals as Slurm, ``timeout`` and ``kill`` deliver them.

Real subprocesses: ``wtftc simulate -j 2`` is sent SIGTERM (it must behave like
SIGINT: a message, exit 143, ``metrics.csv`` equal to the finished cases, no
worker left) or the parent is SIGKILLed (the workers must exit within a few
seconds on their own). Then a resume finishes the study.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from wtftc.sim.sweep import folder_status

ARGS = ["simulate", "--scenario", "nominal7,fault15", "--controller", "reference", "--duration", "3000",
        "--seeds", "3", "-j", "2"]


def _start(out: Path):
    env = dict(os.environ, MPLBACKEND="Agg")
    env.pop("WTFTC_CONFIG_DIR", None)
    return subprocess.Popen([sys.executable, "-m", "wtftc.cli", *ARGS, "--out", str(out)], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)


def _children(pid: int) -> list[int]:
    """Pids whose parent is ``pid`` (from /proc)."""
    out = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                stat = (d / "stat").read_text()
            except OSError:
                continue
            if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
                out.append(int(d.name))
    return out


def _alive(pid: int) -> bool:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] != "Z"


def _wait_for_workers_and_one_case(p, out: Path, timeout=300.0) -> list[int]:
    deadline = time.time() + timeout
    workers: list[int] = []
    while time.time() < deadline:
        workers = [c for c in _children(p.pid) if _alive(c)]
        if len(workers) >= 2 and list((out / "cases").glob("*.done.json")):
            return workers
        assert p.poll() is None, p.stderr.read()
        time.sleep(0.05)
    pytest.fail("the sweep never started two workers and finished a case")


def _gone(pids: list[int], within: float) -> bool:
    deadline = time.time() + within
    while time.time() < deadline:
        if not any(_alive(w) for w in pids):
            return True
        time.sleep(0.1)
    return False


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="needs /proc (Linux)")
def test_sigterm_is_like_sigint_and_sigkill_of_the_parent_leaves_no_worker(tmp_path):
    out = tmp_path / "o"
    # SIGTERM: message, exit 143, metrics.csv == finished cases, workers gone
    p = _start(out)
    workers = _wait_for_workers_and_one_case(p, out)
    p.send_signal(signal.SIGTERM)
    rc = p.wait(timeout=60)
    err = p.stderr.read()
    assert rc == 143, err
    assert "stopped by SIGTERM; finished cases are saved" in err and "Traceback" not in err, err
    assert _gone(workers, 10.0), "a worker outlived SIGTERM of its parent"
    st = folder_status(out)
    assert st.csv_in_sync and 1 <= len(st.finished) < 6
    df = pd.read_csv(out / "metrics.csv")
    assert sorted(df.case_id) == sorted(st.finished)

    # SIGKILL of the parent: the workers notice and exit on their own
    p = _start(out)
    workers = _wait_for_workers_and_one_case(p, out)
    os.kill(p.pid, signal.SIGKILL)
    p.wait(timeout=30)
    assert _gone(workers, 10.0), "workers outlived a SIGKILL of their parent"
    st = folder_status(out)
    assert st.csv_in_sync, "metrics.csv is stale after SIGKILL"

    # the lock died with the killed parent; a resume finishes the rest
    p = _start(out)
    assert p.wait(timeout=600) == 0, p.stderr.read()
    st = folder_status(out)
    assert st.complete and st.csv_in_sync and len(st.finished) == 6


def test_a_signal_whose_exception_was_swallowed_is_not_lost():
    """Raised from a handler, Interrupted can land in a weakref callback ("Exception ignored");
    the CLI then re-raises it at the next progress report (seen in the attack: a SIGTERM that a
    sweep ignored, rc 0)."""
    from wtftc import cli
    from wtftc.errors import Interrupted

    cli._PENDING.clear()
    try:
        cli._on_signal(signal.SIGTERM, None)
    except Interrupted:
        pass  # swallowed, as in a weakref callback
    view = cli._SweepProgressView(1)
    with pytest.raises(Interrupted):
        view.update(None)
    cli._PENDING.clear()
