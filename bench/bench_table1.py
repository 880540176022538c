"""``make table1`` warm (issue 17, target <= 60 s): this tree's recipe beside the release before's.

    .venv/bin/python -m bench.run table1        # about 4 minutes per repeat

"Warm": the controllers are synthesised (``results/controllers/`` of the checkout) and the
numba cache is compiled; every case is simulated anew. Both recipes run in a temporary results
root that holds a copy of ``results/controllers/``, so the checkout's results are left alone:

- *today*: the ``table1:`` recipe of the Makefile, read from it (so it cannot drift): one
  ``wtftc simulate`` for the six studies, a case another study ran copied, not run again;
- *before* (1c5427a's recipe): the six studies each in its own ``wtftc simulate`` with
  ``--no-reuse`` (every case run, a pool per study), the tables and figures in between.

They alternate, ``repeats`` times, so the machine's drift hits both alike. A first run on a
fresh tree compiles the kernels (about 90 s); run the bench twice or after ``make table1``.
"""

from __future__ import annotations

import re
import shutil
import statistics
import subprocess
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
STUDIES = ("table1", "table1_seeds", "constant_winds", "discretization", "discretization_seeds", "airsweep")


def recipe_today() -> list[list[str]]:
    """The commands of the Makefile's ``table1:`` recipe, ``$(BIN)`` and ``$(TABLE1_STUDIES)`` expanded."""
    text = (REPO / "Makefile").read_text()
    studies = re.search(r"^TABLE1_STUDIES\s*:=\s*(\S+)\s*$", text, re.M).group(1)
    block = re.search(r"^table1:.*\n((?:\t.*\n)+)", text, re.M).group(1)
    cmds = []
    for line in block.splitlines():
        line = line.strip().replace("$(TABLE1_STUDIES)", studies)
        words = line.split()
        cmds.append([_exe(words[0]), *[str(REPO / w) if w.startswith("tools/") else w for w in words[1:]]])
    return cmds


def recipe_before() -> list[list[str]]:
    """1c5427a's ``table1:`` recipe, each study's simulate with ``--no-reuse`` (every case run)."""
    w, py = "$(BIN)/wtftc", "$(BIN)/python"
    lines = [
        [w, "synthesize", "--controller", "all"], [w, "tune"],
        [w, "simulate", "--study", "table1"], [w, "table", "--study", "table1"],
        [w, "simulate", "--study", "table1_seeds"], [w, "table", "--study", "table1_seeds", "--gamma"],
        [w, "simulate", "--study", "constant_winds"], [w, "simulate", "--study", "discretization"],
        [w, "table", "--study", "discretization"], [w, "simulate", "--study", "discretization_seeds"],
        [py, str(REPO / "tools" / "tustin_zoh_pairs.py"), "results/discretization_seeds", "--plot",
         "results/discretization_seeds/tustin_zoh_seeds.png"],
        [w, "plot", "fig5", "--study", "table1"], [w, "simulate", "--study", "airsweep"],
        [w, "plot", "sweep", "--study", "airsweep", "--out", "results/table1/air_content_sweep.png"],
    ]
    return [[_exe(c[0]), *c[1:], *(["--no-reuse"] if c[1] == "simulate" else [])] for c in lines]


def _exe(word: str) -> str:
    return str(REPO / ".venv" / "bin" / word.removeprefix("$(BIN)/"))


def _timed(cmds: list[list[str]], root: Path) -> tuple[float, float]:
    """(whole recipe, of it the simulate commands) [s], in ``root`` with the study folders removed."""
    for s in STUDIES:
        shutil.rmtree(root / "results" / s, ignore_errors=True)
    t_sim = 0.0
    t0 = time.perf_counter()
    for c in cmds:
        t1 = time.perf_counter()
        r = subprocess.run(c, cwd=root, capture_output=True, text=True)
        if r.returncode != 0:
            raise RuntimeError(f"{' '.join(c)} failed: {(r.stderr or r.stdout).strip()[-400:]}")
        if "simulate" in c:
            t_sim += time.perf_counter() - t1
    return time.perf_counter() - t0, t_sim


def run(repeats: int = 1) -> list[dict]:
    """Rows for ``make bench`` (bench/run.py): today's recipe and the one before, alternating."""
    src = REPO / "results" / "controllers"
    if not any(src.glob("*.h5")):
        return [{"what": "make table1 warm", "n": "", "median_s": "", "ratio": "",
                 "note": f"skipped: no controllers in {src} (run make table1 once)"}]
    times: dict[str, list[tuple[float, float]]] = {"today": [], "before": []}
    with tempfile.TemporaryDirectory(prefix="wtftc-bench-table1.") as d:
        root = Path(d)
        shutil.copytree(src, root / "results" / "controllers", ignore=shutil.ignore_patterns(".*.lock"))
        for _ in range(repeats):
            times["before"].append(_timed(recipe_before(), root))
            times["today"].append(_timed(recipe_today(), root))
    med = {k: statistics.median(t for t, _ in v) for k, v in times.items()}
    sim = {k: statistics.median(s for _, s in v) for k, v in times.items()}
    return [{
        "what": "make table1 warm (controllers and JIT cached, every case run)", "n": repeats,
        "median_s": med["today"], "ratio": med["before"] / med["today"],
        "note": (f"of it simulate {sim['today']:.1f} s; 1c5427a's recipe (six simulate, every case run), same run: "
                 f"{med['before']:.1f} s (simulate {sim['before']:.1f} s); target <= 60 s (issue 17): "
                 f"{'met' if med['today'] <= 60.0 else 'NOT met'}"),
    }]


if __name__ == "__main__":  # pragma: no cover
    for r in run():
        print(r)
