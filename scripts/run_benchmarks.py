"""Run every benchmark (``scripts/bench/*.py``) and write their results into one JSON file.

``make bench`` runs this. Each benchmark runs in its own process and prints one JSON object;
the file maps each benchmark's name to that object (or to its error and the tail of its
output when it failed) and is written atomically: it appears whole or not at all.

The file is rewritten after each benchmark, so an interrupted run keeps what it finished;
with ``--merge`` the results of an existing file are kept beside the new ones.

Usage: ``python scripts/run_benchmarks.py [--out bench.json] [--only NAME ...] [--merge]``
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BENCH = ROOT / "scripts" / "bench"


def _write(results: dict, out: Path) -> None:
    """``results`` into ``out`` atomically: the file appears whole or not at all."""
    out.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.NamedTemporaryFile("w", dir=out.parent, suffix=".tmp", delete=False) as f:
        json.dump(results, f, indent=2, allow_nan=False)
        tmp = f.name
    os.replace(tmp, out)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0],
                                     formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    parser.add_argument("--out", type=Path, default=Path("bench.json"), help="the JSON file written")
    parser.add_argument("--only", nargs="+", metavar="NAME",
                        help="run only these benchmarks (file stems), in this order")
    parser.add_argument("--merge", action="store_true", help="keep the other results of an existing --out file")
    args = parser.parse_args()
    scripts = sorted(p for p in BENCH.glob("*.py") if not p.name.startswith("_"))
    if args.only:
        unknown = sorted(set(args.only) - {p.stem for p in scripts})
        if unknown:
            print(f"run_benchmarks: unknown benchmark(s) {unknown}; known: {[p.stem for p in scripts]}", file=sys.stderr)
            return 2
        scripts = [BENCH / f"{name}.py" for name in args.only]
    # the benchmarks and the commands they time import the workbench of this checkout
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")]))}
    results: dict = json.loads(args.out.read_text()) if args.merge and args.out.exists() else {}
    failed = 0
    for i, script in enumerate(scripts, 1):
        print(f"[{i}/{len(scripts)}] {script.stem} ...", file=sys.stderr, flush=True)
        t0 = time.perf_counter()
        proc = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, env=env, cwd=ROOT)
        wall = time.perf_counter() - t0
        try:
            results[script.stem] = {**json.loads(proc.stdout), "bench_wall_s": wall} if proc.returncode == 0 else None
        except json.JSONDecodeError:
            results[script.stem] = None
        if results[script.stem] is None:
            failed += 1
            results[script.stem] = {"error": f"exit code {proc.returncode}", "bench_wall_s": wall,
                                    "stderr_tail": proc.stderr[-2000:]}
        print(f"[{i}/{len(scripts)}] {script.stem}: {'failed' if 'error' in results[script.stem] else 'done'} "
              f"in {wall:.0f} s", file=sys.stderr, flush=True)
        _write(results, args.out)
    print(f"wrote {args.out} ({len(scripts) - failed} of {len(scripts)} benchmarks succeeded)", file=sys.stderr)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
