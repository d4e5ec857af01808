#!/usr/bin/env python3
"""Feed rrins-mj a corpus of hostile inputs and tabulate how well it handles each class.

The corpus (tests/hostile_cases.py) holds corrupted logs (truncated, bit-flipped, wrong dtypes,
NaN samples, inconsistent metadata), unwritable outputs, invalid or absurd scenarios, bad
Monte Carlo options and resumes, estimates that could silently go wrong, and API edge cases.
Every case runs against whichever ``rrins_mj`` is importable, in its own temporary directory,
as ``sys.executable -m rrins_mj ...`` or ``python -c SNIPPET``, with a per-case timeout and a
4 GiB address-space cap (so no case can take the machine down), and is judged "handled" or not
by the rule in the corpus module's docstring.

    PYTHONPATH=/work/old  python3 scripts/probe_hostile.py            # probe another checkout
    python3 scripts/probe_hostile.py --class "log:" --json probe.json  # one family, details
    python3 scripts/probe_hostile.py --list                            # the cases, not run

Exit status: 0 when every applicable case was handled, 1 otherwise, 2 on a usage error.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor, as_completed
from pathlib import Path

sys.dont_write_bytecode = True
HERE = Path(__file__).resolve().parent
TESTS = HERE.parent / "tests"


def parse_args(argv=None):
    p = argparse.ArgumentParser(
        prog="probe_hostile.py",
        description="Run the hostile-input corpus against the importable rrins_mj and print, "
                    "per class, how many cases it handled well and the first failure.",
        epilog="Set PYTHONPATH to probe another checkout, e.g. PYTHONPATH=/work/old.")
    p.add_argument("--class", dest="cls", action="append", default=[], metavar="TEXT",
                   help="only classes whose name contains TEXT (repeatable; case-insensitive)")
    p.add_argument("--case", action="append", default=[], metavar="ID",
                   help="only the case with this id (repeatable)")
    p.add_argument("--quick", action="store_true",
                   help="only the representative subset used by tests/test_hostile_inputs.py")
    p.add_argument("--jobs", type=int, default=os.cpu_count() or 2,
                   help="cases run in parallel (default: the number of CPUs)")
    p.add_argument("--timeout", type=float, default=None,
                   help="per-case timeout in s (default: 30, or the case's own)")
    p.add_argument("--json", metavar="FILE", default=None, help="write every case's result")
    p.add_argument("--keep", action="store_true", help="keep the case directories")
    p.add_argument("--list", action="store_true", help="list the selected cases and exit")
    p.add_argument("--failures", action="store_true",
                   help="after the table, list every unhandled case with its failure mode")
    args = p.parse_args(argv)
    if args.jobs < 1:
        p.error("--jobs must be >= 1")
    if args.timeout is not None and not args.timeout > 0:
        p.error("--timeout must be > 0")
    return args


def select(cases, args):
    out = []
    for c in cases:
        if args.cls and not any(t.lower() in c.cls.lower() for t in args.cls):
            continue
        if args.case and c.cid not in args.case:
            continue
        if args.quick and not c.quick:
            continue
        out.append(c)
    return out


def short(s: str, n: int) -> str:
    s = " ".join(str(s).split())
    return s if len(s) <= n else s[:n - 1] + "…"


def table(verdicts, classes) -> str:
    rows = []
    for cls in classes:
        vs = [v for v in verdicts if v.cls == cls]
        if not vs:
            continue
        app = [v for v in vs if v.status != "n/a"]
        good = [v for v in app if v.status == "handled"]
        bad = [v for v in app if v.status == "unhandled"]
        na = len(vs) - len(app)
        first = f"{bad[0].cid}: {bad[0].mode}" if bad else ("n/a: " + vs[0].mode if not app
                                                            else "-")
        rows.append((cls, f"{len(app)}" + (f" (+{na} n/a)" if na else ""),
                     f"{len(good)}/{len(app)}" if app else "n/a", first))
    w0 = max([len(r[0]) for r in rows] + [5])
    w1 = max([len(r[1]) for r in rows] + [5])
    lines = [f"{'class':<{w0}}  {'cases':>{w1}}  {'handled':>8}  first failing example",
             f"{'-' * w0}  {'-' * w1}  {'-' * 8}  {'-' * 21}"]
    for cls, n, h, first in rows:
        lines.append(f"{cls:<{w0}}  {n:>{w1}}  {h:>8}  {short(first, 150)}")
    app = [v for v in verdicts if v.status != "n/a"]
    good = sum(v.status == "handled" for v in app)
    lines.append(f"{'-' * w0}  {'-' * w1}  {'-' * 8}")
    lines.append(f"{'total':<{w0}}  {len(app):>{w1}}  {good:>8}  "
                 f"({len(verdicts) - len(app)} n/a, {len(app) - good} unhandled)")
    return "\n".join(lines)


def main(argv=None) -> int:
    args = parse_args(argv)
    sys.path.insert(0, str(TESTS))
    import hostile_cases as hc

    cases = select(hc.CASES, args)
    if args.list:
        for c in cases:
            print(f"{c.cls:<62} {c.cid}{'  [quick]' if c.quick else ''}")
        print(f"{len(cases)} cases")
        return 0
    if not cases:
        print("no case matches the selection", file=sys.stderr)
        return 2

    import rrins_mj

    root = Path(tempfile.mkdtemp(prefix="rrins-probe-"))
    root.chmod(0o755)
    ctx = hc.Context(root)
    version = getattr(rrins_mj, "__version__", "?")
    print(f"rrins_mj {version} from {rrins_mj.__file__}")
    print(f"python {sys.executable}; child PYTHONPATH={ctx.env['PYTHONPATH']}")
    print(f"{len(cases)} cases, {args.jobs} in parallel, timeout "
          f"{args.timeout or hc.DEFAULT_TIMEOUT_S:g} s, memory cap "
          f"{hc.MEMORY_CAP_BYTES / 2**30:g} GiB, work dir {root}", flush=True)
    base = root / "cases"
    base.mkdir()
    t0 = time.perf_counter()
    verdicts = {}
    with ThreadPoolExecutor(max_workers=args.jobs) as pool:
        futs = {pool.submit(hc.run_case, c, ctx, base, keep=args.keep,
                                   timeout=args.timeout): c for c in cases}
        done = 0
        for fut in as_completed(futs):
            c = futs[fut]
            try:
                v = fut.result()
            except Exception as exc:  # noqa: BLE001 - a harness bug must not hide the rest
                v = hc.Verdict(c.cid, c.cls, "unhandled", f"probe error: {type(exc).__name__}: "
                               f"{exc}")
            verdicts[c.cid] = v
            done += 1
            mark = {"handled": ".", "unhandled": "F", "n/a": "-"}[v.status]
            print(mark, end="" if done % 80 else "\n", flush=True)
    print(f"\n{time.perf_counter() - t0:.0f} s\n")
    ordered = [verdicts[c.cid] for c in cases]
    print(table(ordered, hc.classes()))
    if args.failures:
        print("\nunhandled cases:")
        for v in ordered:
            if v.status == "unhandled":
                print(f"  {v.cid:<44} {short(v.mode, 140)}")
    if args.json:
        Path(args.json).write_text(json.dumps({
            "rrins_mj": rrins_mj.__file__, "version": version, "python": sys.executable,
            "cases": [v.to_dict() for v in ordered]}, indent=1))
        print(f"\nwrote {args.json}")
    if not args.keep:
        import shutil

        hc._make_writable(root)
        shutil.rmtree(root, ignore_errors=True)
    else:
        print(f"kept {root}")
    return 0 if all(v.status != "unhandled" for v in ordered) else 1


if __name__ == "__main__":
    sys.exit(main())
