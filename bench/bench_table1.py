"""``make table1`` warm (issue 17, target <= 60 s): this tree's recipe beside the release before's.

    .venv/bin/python -m bench.run table1        # about 5 minutes per repeat

"Warm": the controllers are synthesised (``results/controllers/`` of the checkout) and the
numba cache is compiled; every case is simulated anew. Both recipes run in a temporary results
root that holds a copy of ``results/controllers/``, so the checkout's results are left alone:

- *today*: the ``table1:`` recipe of the Makefile, read from it (so it cannot drift): one
  ``wtftc simulate`` for the six studies, a case another study ran copied, not run again;
- *before* (1c5427a's recipe): the six studies each in its own ``wtftc simulate`` with
  ``--no-reuse`` (every case run, a pool per study), the tables and figures in between.

They alternate, ``repeats`` times, so the machine's drift hits both alike. A first run on a
fresh tree compiles the kernels (about 90 s); run the bench twice or after ``make table1``.

Two more rows, from the same run:

- *the recipe the target was set against* (:data:`FILING_COMMIT`): today's code and commands on
  the five studies with the controllers they had when issue 17 was filed (no
  discretization_seeds, no PFTC variants or rigid-model designs), in a root of its own;
- *the floor*: the kernel time of every case today's recipe ran (:func:`kernel_floor`, from the
  cases' records) over the workers, plus the time of the recipe's other commands. No sweep,
  scheduling or storage change can take ``make table1`` below it; only faster kernels can.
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


#: Issue 17's first commit (9483263; it changed no study): the recipe the issue's target (<= 60 s, from
#: ~152 s) was set against. Its studies had these controllers; discretization_seeds (issue 11) and
#: the tustin_zoh_pairs plot came later, as did the PFTC variants and the rigid-model designs.
FILING_COMMIT = "9483263"
FILING_CONTROLLERS = {
    "table1": ["aftc", "pftc", "reference", "benchmark_pi"],
    "table1_seeds": ["aftc", "pftc", "reference", "benchmark_pi"],
    "constant_winds": ["aftc", "reference", "benchmark_pi"],
    "discretization": ["aftc", "aftc_zoh", "pftc", "pftc_zoh"],
    "airsweep": ["aftc", "pftc", "reference"],
}


def recipe_at_filing(root: Path) -> list[list[str]]:
    """Today's recipe on the studies of :data:`FILING_COMMIT`: the five studies with the controllers
    they had (written to ``root/configs/studies``, first on the config search path; everything else
    as shipped today), without discretization_seeds and its plot."""
    import yaml

    from wtftc.config import resolve

    d = root / "configs" / "studies"
    d.mkdir(parents=True, exist_ok=True)
    for name, ctrls in FILING_CONTROLLERS.items():
        doc = yaml.safe_load(Path(resolve("study", name)).read_text())
        doc["controllers"] = ctrls
        (d / f"{name}.yaml").write_text(yaml.safe_dump(doc, sort_keys=False))
    out = []
    for c in recipe_today():
        if "tustin_zoh_pairs.py" in " ".join(c):
            continue
        if "simulate" in c:
            c = [*c[:-1], ",".join(FILING_CONTROLLERS)]
        out.append(c)
    return out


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


def kernel_floor(root: Path) -> tuple[int, float, dict[str, float]]:
    """The cases a recipe ran in ``root`` (each config hash once: a copied case is not run again):
    (count, their kernel time [s], the kernel time [s] by kind: Tustin LPV, ZOH LPV (a controller
    named ``*_zoh``, as every shipped ZOH variant is), the PIs).

    Read from the completion records (``cases/*.done.json``, the ``kernel_time`` each worker
    measured), so it is the work of that very run. ``simulate`` on ``jobs`` workers cannot take less
    than this total over ``jobs``, whatever its overheads: the floor the bench row reports."""
    import json

    seen: dict[str, dict] = {}
    for s in STUDIES:
        for f in sorted((root / "results" / s / "cases").glob("*.done.json")):
            row = json.loads(f.read_text())["row"]
            seen.setdefault(row["config_hash"], row)
    kinds = {"Tustin LPV": 0.0, "ZOH LPV": 0.0, "PI": 0.0}
    for row in seen.values():
        k = "PI" if row["controller_type"] != "lpv" else ("ZOH LPV" if row["controller"].endswith("_zoh") else "Tustin LPV")
        kinds[k] += float(row["kernel_time"])
    return len(seen), sum(kinds.values()), kinds


def run(repeats: int = 1) -> list[dict]:
    """Rows for ``make bench`` (bench/run.py): today's recipe and the one before, alternating."""
    src = REPO / "results" / "controllers"
    if not any(src.glob("*.h5")):
        return [{"what": "make table1 warm", "n": "", "median_s": "", "ratio": "",
                 "note": f"skipped: no controllers in {src} (run make table1 once)"}]
    from wtftc.sim.executors import default_jobs

    jobs = default_jobs()
    times: dict[str, list[tuple[float, float]]] = {"today": [], "before": [], "filing": []}
    floors: list[tuple[int, float, dict[str, float]]] = []
    with tempfile.TemporaryDirectory(prefix="wtftc-bench-table1.") as d:
        root = Path(d)
        shutil.copytree(src, root / "results" / "controllers", ignore=shutil.ignore_patterns(".*.lock"))
        filing_root = root / "filing"
        shutil.copytree(src, filing_root / "results" / "controllers", ignore=shutil.ignore_patterns(".*.lock"))
        filing = recipe_at_filing(filing_root)
        for _ in range(repeats):
            times["before"].append(_timed(recipe_before(), root))
            times["today"].append(_timed(recipe_today(), root))
            floors.append(kernel_floor(root))
            times["filing"].append(_timed(filing, filing_root))
    med = {k: statistics.median(t for t, _ in v) for k, v in times.items()}
    sim = {k: statistics.median(s for _, s in v) for k, v in times.items()}
    other = statistics.median(t - s for t, s in times["today"])
    n_cases, ksum, kinds = sorted(floors, key=lambda f: f[1])[len(floors) // 2]  # the median run
    floor = ksum / jobs + other
    return [{
        "what": "make table1 warm (controllers and JIT cached, every case run)", "n": repeats,
        "median_s": med["today"], "ratio": med["before"] / med["today"],
        "note": (f"of it simulate {sim['today']:.1f} s; 1c5427a's recipe (six simulate, every case run), same run: "
                 f"{med['before']:.1f} s (simulate {sim['before']:.1f} s); target <= 60 s (issue 17): "
                 f"{'met' if med['today'] <= 60.0 else 'NOT met'}"),
    }, {
        "what": f"  the recipe issue 17 was set against ({FILING_COMMIT}'s studies), today's code", "n": repeats,
        "median_s": med["filing"], "ratio": "",
        "note": (f"simulate {sim['filing']:.1f} s; " + "; ".join(f"{k}: {', '.join(v)}" for k, v in FILING_CONTROLLERS.items())
                 + f" (no discretization_seeds); <= 60 s: {'met' if med['filing'] <= 60.0 else 'NOT met'}"),
    }, {
        "what": "  make table1 floor with these kernels (no overhead at all)", "n": repeats,
        "median_s": floor, "ratio": "",
        "note": (f"the {n_cases} cases' kernel time {ksum:.1f} s ("
                 + ", ".join(f"{k} {v:.1f} s" for k, v in kinds.items())
                 + f") over {jobs} workers, plus the other commands {other:.1f} s: "
                 + ("below 60 s" if floor <= 60.0 else
                    f"above 60 s, so no sweep or scheduling change can meet the target; the kernels would have "
                    f"to run {ksum / max(jobs * (60.0 - other), 1e-9):.2f}x faster")),
    }]


if __name__ == "__main__":  # pragma: no cover
    for r in run():
        print(r)
