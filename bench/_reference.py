"""Side-by-side kernel timings (issue 17): this checkout against a kept reference commit, in one bench run.

The reference is the source tree of ``REF_COMMIT`` (the code before the issue-17
kernel work: S-form LPV step with per-sample allocations, the fault estimator with
66 transcendentals per sample), extracted once with ``git archive`` into
``$TMPDIR/wtftc-bench-ref-<commit>`` (no worktree: the repository is not
touched). Both trees run the same timing script (:data:`SCRIPT`) in a fresh
process with ``PYTHONPATH`` set to the tree, so each imports its own ``wtftc``
(the script checks it did) and its own numba cache (keyed by the source hash:
the reference compiles once per machine, ~1-2 min). LPV controllers come from
this checkout's ``results/controllers/`` (their cache key covers only the
synthesis sources, which the kernel work does not touch).

Each process: a 10 s warm-up run, then ``n`` runs of 5000 s (seed 1); it returns the
kernel wall times, the kernel CPU times (``time.thread_time``, less sensitive to other
load on the machine) and int e^2 of the first run.
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
REF_COMMIT = "4c435fc52cc38084d9da05f6d38a1214121b40d6"  # before the issue-17 kernel work (branch k17)
# the release before the kernel's reference-counting work (the time loop without numba's NRT, the Cp/Ct
# power form per knot cell): the second reference of the PI and LPV rows
PREV_COMMIT = "dbc3e229117b6794b914a056389e4e7152f6e684"

SCRIPT = r"""
import json, sys
from pathlib import Path
kind, n, root, tree = sys.argv[1], int(sys.argv[2]), Path(sys.argv[3]), Path(sys.argv[4])
import wtftc
if Path(wtftc.__file__).resolve().parent != (tree / "wtftc").resolve():
    raise SystemExit(f"imported {wtftc.__file__}, not the tree {tree}")
from wtftc.sim.kernel import simulate
if kind == "pi":
    from bench.bench_kernel import _setup
    t, sc, spec = _setup()
else:
    import dataclasses
    from wtftc.config import load_controller, load_scenario
    from wtftc.params import Turbine
    from wtftc.sim.factory import build_controller
    name, _, variant = kind.partition(":")
    t = Turbine()
    sc = load_scenario("nominal7")
    spec = build_controller(load_controller(name), t, sc, root=root)
    if variant == "explicit":  # the pre-issue-17 step: (24) and the Tustin inverse (ZOH: the exponential) at every sample
        from wtftc.control.lpv_runtime import H_EXPLICIT
        p = spec.params.copy()
        p[H_EXPLICIT] = 1.0
        spec = dataclasses.replace(spec, params=p)
simulate(t, sc, spec, duration=10.0, seed=1)  # warm-up (JIT cache load)
rs = [simulate(t, sc, spec, duration=5000.0, seed=1) for _ in range(n)]
print(json.dumps({"kernel": [r.kernel_time for r in rs], "cpu": [r.info["kernel_cpu_time"] for r in rs],
                  "ise": rs[0].ise_omega_g, "status": rs[0].status}))
"""


def reference_tree(commit: str = REF_COMMIT) -> Path:
    """The source tree of ``commit``, extracted once (``git archive``, no worktree)."""
    dest = Path(tempfile.gettempdir()) / f"wtftc-bench-ref-{commit[:12]}"
    if (dest / "wtftc" / "__init__.py").exists():
        return dest
    tmp = Path(tempfile.mkdtemp(prefix=dest.name + ".", dir=dest.parent))
    arch = subprocess.run(["git", "-C", str(ROOT), "archive", commit], check=True, capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", str(tmp)], input=arch, check=True)
    try:
        tmp.rename(dest)
    except OSError:  # another bench extracted it meanwhile
        pass
    return dest


def timed(tree: Path, kind: str, n: int) -> dict:
    """Run :data:`SCRIPT` for ``kind`` (``pi``, ``aftc``, ``pftc``, ``aftc:explicit`` ...) in ``tree``."""
    env = dict(os.environ, PYTHONPATH=str(tree))
    out = subprocess.run([sys.executable, "-c", SCRIPT, kind, str(n), str(ROOT), str(tree)], cwd=str(tree),
                         env=env, capture_output=True, text=True)
    if out.returncode != 0:
        raise RuntimeError(f"{kind} in {tree}: {out.stderr.strip().splitlines()[-1:]}")
    res = json.loads(out.stdout.strip().splitlines()[-1])
    res["kernel_median"] = statistics.median(res["kernel"])
    res["cpu_median"] = statistics.median(res["cpu"])
    return res


def row(what: str, n: int, today: dict, ref: dict, target_s: float, ref_label: str) -> dict:
    """One bench row: today's median kernel time, ratio = reference/today, the target verdict and int e^2."""
    t, r = today["kernel_median"], ref["kernel_median"]
    tc, rc = today["cpu_median"], ref["cpu_median"]
    if t <= target_s:
        verdict = "met"
    elif tc <= target_s:
        verdict = "met on CPU time only (wall time over it: machine load)"
    else:
        verdict = "NOT met"
    rel = abs(today["ise"] - ref["ise"]) / abs(ref["ise"])
    return {
        "what": what, "n": n, "median_s": t, "ratio": r / t,
        "note": (f"{ref_label} {r:.3f} s; CPU {tc:.3f} vs {rc:.3f} s (ratio {rc / tc:.2f}); "
                 f"target <= {target_s:g} s: {verdict}; int e^2 {today['ise']:.10g} vs {ref['ise']:.10g} "
                 f"(rel {rel:.1e})"),
    }
