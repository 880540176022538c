"""Run selected doctests of a module (shared by the API tests)."""

from __future__ import annotations

import doctest


def run_doctests(obj, *, only=None, skip=(), globs=None):
    """Run the doctests of ``obj`` (names containing ``only``; not those in ``skip``); (failed, attempted)."""
    finder = doctest.DocTestFinder(exclude_empty=True)
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    for t in finder.find(obj, globs={} if globs is None else dict(globs)):
        if (only is not None and only not in t.name) or any(k in t.name for k in skip):
            continue
        t.globs.update(globs or {})
        runner.run(t)
    r = runner.summarize(verbose=False)
    return r.failed, r.attempted
