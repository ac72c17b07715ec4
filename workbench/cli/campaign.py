"""Commands on campaigns: ``campaign`` and ``campaign-report``."""

from __future__ import annotations

import argparse
import importlib.util
import sys
from pathlib import Path

from workbench.cli.common import output_options, print_json, progress_bar
from workbench.errors import ConfigError
from workbench.experiments.campaign import MANIFEST, job_status, run_campaign
from workbench.experiments.campaign_spec import count_jobs, load_spec
from workbench.experiments.report import MIN_JOBS_FOR_PERCENTILES, few_jobs_rows, report_markdown, write_report
from workbench.io.manifest import read_manifest
from workbench.io.output import check_output_dir
from workbench.resources import builtin_campaigns

__all__ = ["register"]


def _list_specs(args: argparse.Namespace) -> int:
    """The shipped campaign specs, a line each: name, jobs, what it runs."""
    rows = []
    for name in sorted(builtin_campaigns()):
        spec, _ = load_spec(name)
        rows.append({"name": name, "jobs": count_jobs(spec), "description": spec.description})
    if args.json:
        print_json(rows)
    else:
        width = max(len(r["name"]) for r in rows)
        for r in rows:
            print(f"{r['name']:<{width}}  {r['jobs']:>4} jobs  {r['description']}")
        print("run one: workbench campaign NAME [--workers N] [--out DIR]")
    return 0


def cmd_campaign(args: argparse.Namespace) -> int:
    if args.list:
        return _list_specs(args)
    if args.spec is None:
        raise ConfigError("campaign needs a SPEC (a TOML file or a built-in name; --list shows the built-in ones)")
    spec, raw = load_spec(args.spec)
    out = Path(args.out) if args.out is not None else Path("runs") / "campaigns" / spec.name
    if not (out / MANIFEST).exists():  # a campaign's own folder resumes; any other must be new or empty
        check_output_dir(out, "campaign")
    if args.backend == "ray":
        if importlib.util.find_spec("ray") is None:
            raise ConfigError("--backend ray needs Ray: pip install 'workbench[ray]'")
    failures: list[dict[str, str]] = []

    def note(outcome) -> None:
        if outcome.result["status"] == "failed":
            failures.append({"job_id": outcome.job_id, "error": outcome.result["error"]})

    with progress_bar(not args.no_progress, spec.name, "job") as progress:
        counts = run_campaign(spec, out, backend=args.backend, workers=args.workers, address=args.address,
                              raw_spec=raw, on_outcome=note, progress=progress)
    failed_total = sum(job_status(Path(out), j) == "failed" for j in _campaign_job_ids(Path(out)))
    report = {"campaign": spec.name, "out": str(out), "backend": args.backend, **counts,
              "failed_total": failed_total, "failures": failures}
    if args.json:
        print_json(report)
    else:
        print(f"campaign {spec.name}: {counts['jobs']} jobs, {counts['skipped']} already done, ran {counts['ran']} "
              f"({counts['ok']} ok, {counts['failed']} failed) in {counts['wall_s']:.1f} s -> {out}")
        for f in failures:
            print(f"  failed {f['job_id']}: {f['error']}", file=sys.stderr)
        print(f"  report: workbench campaign-report {out}")
    return 1 if failed_total else 0


def _campaign_job_ids(out: Path) -> list[str]:
    return read_manifest(out, MANIFEST)["job_ids"]


def cmd_campaign_report(args: argparse.Namespace) -> int:
    if not (args.dir / MANIFEST).exists():
        raise ConfigError(f"{args.dir} is not a campaign directory (no {MANIFEST}); run `workbench campaign` first")
    report = write_report(args.dir)
    few = few_jobs_rows(report)
    if few:
        print(f"workbench: warning: {len(few)} of {len(report['table'])} rows rest on fewer than "
              f"{MIN_JOBS_FOR_PERCENTILES} jobs (as few as {min(r['jobs'] for r in few)}): their 5th and 95th "
              "percentiles are little more than the extremes", file=sys.stderr)
    if args.json:
        print_json(report)
    else:
        print(report_markdown(report))
        print(f"written: {args.dir / 'report.md'}, {args.dir / 'report.json'}"
              + (f", {args.dir / 'report.svg'} and .png" if report["table"] else ""))
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add the commands of this module to the ``workbench`` parser."""
    p = sub.add_parser("campaign", help="run (or resume) a campaign of many runs",
                       description="Expand a campaign spec (TOML: scenarios or random days x faults x seeds x "
                       "controller variants and settings) into jobs and run them in parallel, one result directory "
                       "per job under OUT/jobs. Finished jobs are skipped, so rerunning resumes; a failed job is "
                       "recorded with its error and the others go on (exit code 1 if any job failed). SPEC is a "
                       "TOML file or a built-in spec name (" + ", ".join(builtin_campaigns()) + ").")
    p.add_argument("spec", nargs="?", help="campaign spec: TOML file or built-in name")
    p.add_argument("--list", action="store_true", help="list the built-in specs, a line each, and exit")
    p.add_argument("--backend", choices=["local", "ray"], default="local",
                   help="local process pool or Ray (pip install 'workbench[ray]')")
    p.add_argument("--workers", type=int, help="worker processes / Ray CPUs (default: all cores)")
    p.add_argument("--address", help="Ray cluster address (e.g. auto or ray://host:10001); default: start a local Ray")
    p.add_argument("--out", type=Path, help="campaign directory (default runs/campaigns/NAME)")
    output_options(p)
    p.set_defaults(func=cmd_campaign)

    p = sub.add_parser("campaign-report", help="metric distributions of a campaign",
                       description="Median and 5th/95th percentiles of each run metric per controller and fault "
                       "kind; writes report.md, report.json and report.svg / .png into DIR.")
    p.add_argument("dir", type=Path, help="campaign directory")
    output_options(p, progress=False)
    p.set_defaults(func=cmd_campaign_report)
