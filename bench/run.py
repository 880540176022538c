"""Run every benchmark module and print one table.

    python -m bench.run [NAME ...]

Discovers ``bench/bench_*.py``; each module exposes ``run() -> list[dict]``
with the keys ``what``, ``n``, ``median_s``, ``ratio``, ``note``. A module
without ``run()`` is listed as skipped. Give names (``kernel``) to run only
those. This is a script: it prints.
"""

from __future__ import annotations

import importlib
import sys
import time
from pathlib import Path

from tabulate import tabulate

HERE = Path(__file__).resolve().parent


def discover(names: list[str] | None = None) -> list[str]:
    """Module names ``bench.bench_*`` in this folder (optionally filtered)."""
    mods = sorted(p.stem for p in HERE.glob("bench_*.py"))
    if names:
        mods = [m for m in mods if m.removeprefix("bench_") in names or m in names]
    return [f"bench.{m}" for m in mods]


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    rows = []
    for mod_name in discover(argv):
        mod = importlib.import_module(mod_name)
        fn = getattr(mod, "run", None)
        if fn is None:
            rows.append({"what": mod_name, "n": "", "median_s": "", "ratio": "", "note": "skipped: no run()"})
            continue
        t0 = time.perf_counter()
        try:
            res = fn()
        except Exception as e:  # a failing benchmark is reported, the others still run
            rows.append({"what": mod_name, "n": "", "median_s": "", "ratio": "", "note": f"FAILED: {e!r}"})
            continue
        for r in res:
            rows.append(r)
        print(f"# {mod_name}: {time.perf_counter() - t0:.1f} s", file=sys.stderr)
    table = [
        [r["what"], r["n"], _fmt(r["median_s"]), _fmt(r["ratio"]), r["note"]] for r in rows
    ]
    print(tabulate(table, headers=["what", "n", "median [s]", "ratio", "note"], tablefmt="github"))
    return 0


def _fmt(x):
    if isinstance(x, float):
        return f"{x:.4g}"
    return x


if __name__ == "__main__":
    raise SystemExit(main())
