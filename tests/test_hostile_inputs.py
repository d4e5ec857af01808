"""rrins-mj handles hostile inputs well: a representative subset of tests/hostile_cases.py.

Each case builds a corrupted log, an unwritable output, an invalid or absurd scenario, a bad
option or an API edge in a temporary directory, runs ``python -m rrins_mj ...`` (or a Python
snippet) with the rrins_mj that this test imports, under a timeout and a 4 GiB memory cap, and
asserts it is *handled*: a bad input gives exit status 2 and one ``rrins-mj: error:`` line (API:
one ``RrinsError``), an input that could give a silent wrong answer is refused or flagged
(or answered correctly), a valid input works, never a traceback, never a half-written file
(the rule is in the docstring of hostile_cases.py).

The cases the package does not handle yet are expected failures, listed in KNOWN_UNHANDLED:
remove a case from the set once it is handled (it then shows as XPASS until removed). The
whole corpus, with a table per class, is ``python3 scripts/probe_hostile.py``.
"""

from __future__ import annotations

import os
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
import hostile_cases as hc  # noqa: E402

#: Subset cases not handled well yet (none: every case of the corpus is handled; add a case's id
#: here, with its failure mode, while a fix is pending).
KNOWN_UNHANDLED: set[str] = set()

SUBSET = [c for c in hc.CASES if c.quick]
_JOBS = max(1, min(2, os.cpu_count() or 1))


def _params():
    out = []
    for c in SUBSET:
        marks = ()
        if c.cid in KNOWN_UNHANDLED:
            marks = pytest.mark.xfail(strict=False, reason=f"not handled yet: {c.cls}")
        out.append(pytest.param(c.cid, id=c.cid, marks=marks))
    return out


@pytest.fixture(scope="module")
def verdicts(request, tmp_path_factory):
    """Run every selected case of this module up front, two at a time; cid -> Verdict."""
    wanted = [item.callspec.params["cid"] for item in request.session.items
              if item.module is request.module and hasattr(item, "callspec")
              and "cid" in item.callspec.params]
    root = tmp_path_factory.mktemp("hostile")
    root.chmod(0o755)
    ctx = hc.Context(root)
    base = root / "cases"
    base.mkdir()
    with ThreadPoolExecutor(max_workers=_JOBS) as pool:
        futs = {cid: pool.submit(hc.run_case, hc.by_id(cid), ctx, base) for cid in wanted}
        return {cid: f.result() for cid, f in futs.items()}


@pytest.mark.parametrize("cid", _params())
def test_hostile_input_is_handled(cid, verdicts):
    v = verdicts[cid]
    if v.status == "n/a":
        pytest.skip(v.mode)
    assert v.status == "handled", (f"[{v.cls}] {v.cid}: {v.mode}\n  command: {v.command}\n"
                                   f"  exit {v.rc}, last stderr line: {v.stderr_tail}")


def test_corpus_is_well_formed():
    ids = [c.cid for c in hc.CASES]
    assert len(ids) == len(set(ids))
    assert 150 <= len(ids) <= 400
    assert KNOWN_UNHANDLED <= {c.cid for c in SUBSET}, "stale KNOWN_UNHANDLED entries"
    for c in hc.CASES:
        assert c.cls and c.cid and callable(c.build)
    slow = {"scenario: huge dwell 1e6 s (memory)"}  # minutes of allocation: probe only
    assert {c.cls for c in SUBSET} | slow == set(hc.classes())
