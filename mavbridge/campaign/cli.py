"""`mavbridge campaign FILE.toml [--scheduler tcp://HOST:PORT] [--workers N] [--resume] [--out DIR]
[--only RUN_ID]`

Flies every run of the campaign file (docs/campaigns.md), writes the table, the trajectories and
report.html into DIR (default: NAME_results beside the current directory's files), and prints
the verdict. Exit codes: 0 every run passed, 1 some run failed, 2 bad input, 130 interrupted
(finished runs are kept: run again with --resume).
"""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path


def _workers(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"workers {text!r} is not an integer") from None
    if not 1 <= value <= 1024:
        raise argparse.ArgumentTypeError(f"workers {text!r} must be in 1..1024")
    return value


def _scheduler(text: str) -> str:
    if "://" not in text or not text.split("://", 1)[1]:
        raise argparse.ArgumentTypeError(f"scheduler {text!r} must be an address like tcp://HOST:PORT")
    return text


def make_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="mavbridge campaign",
                                description="Fly a campaign of PX4 or ArduPilot missions on quad.fmu, on Dask.")
    p.add_argument("file", type=Path, help="the campaign file (TOML)")
    p.add_argument("--scheduler", type=_scheduler, metavar="tcp://HOST:PORT",
                   help="an existing dask.distributed scheduler (default: a local cluster)")
    p.add_argument("--workers", type=_workers, help="local cluster: worker processes (default: one per core)")
    p.add_argument("--resume", action="store_true", help="skip the runs DIR already holds")
    p.add_argument("--out", type=Path, metavar="DIR", help="results folder (default: NAME_results)")
    p.add_argument("--only", action="append", metavar="RUN_ID",
                   help="fly only this run (repeatable): the same conditions, seeds and gusts as in the campaign")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    return p


def main(argv: list[str] | None = None) -> int:
    args = make_parser().parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format="mavbridge campaign: %(message)s", stream=sys.stderr)
    from .runner import choose_fmu, run_campaign
    from .spec import CampaignError, load_campaign
    from .store import Store

    try:
        campaign = load_campaign(args.file)
    except CampaignError as error:
        print(f"mavbridge campaign: {error}", file=sys.stderr)
        return 2
    binary = Path(campaign.binary)
    if args.scheduler is None and not binary.exists():
        print(f"mavbridge campaign: {args.file}: the {campaign.autopilot} binary {campaign.binary!r} does not exist",
              file=sys.stderr)
        return 2
    out = args.out or Path(f"{campaign.name}_results")
    runs = campaign.expand()
    if args.only:
        unknown = sorted(set(args.only) - {r["run_id"] for r in runs})
        if unknown:
            print(f"mavbridge campaign: {args.file} has no run {unknown[0]!r} (its runs: "
                  f"{', '.join(r['run_id'] for r in runs[:5])}{' ...' if len(runs) > 5 else ''})", file=sys.stderr)
            return 2
        runs = [r for r in runs if r["run_id"] in set(args.only)]
    store = Store(out)
    done = store.finished() & {r["run_id"] for r in runs}
    if done and not args.resume:
        print(f"mavbridge campaign: {out} already holds {len(done)} finished run(s) of this campaign: "
              f"--resume to go on with them, or choose another --out", file=sys.stderr)
        return 2
    fmu = None
    if args.scheduler is None:  # the local workers fly this one; remote ones choose their own
        fmu = choose_fmu(campaign.fmu, lambda text: print(f"mavbridge campaign: {text}", file=sys.stderr))
        if campaign.fmu != "native":
            print(f"mavbridge campaign: flying {fmu.name}", file=sys.stderr)
    print(f"mavbridge campaign: {len(runs)} runs of {campaign.autopilot} ({len(done)} already done) -> {out}",
          file=sys.stderr)
    try:
        import dask.distributed  # noqa: F401
        import pyarrow  # noqa: F401
        import tqdm  # noqa: F401
    except ImportError as error:
        print(f"mavbridge campaign needs the sweep extra ({error.name} is missing): pip install 'quadfmu[sweep]'",
              file=sys.stderr)
        return 2
    rows, interrupted = run_campaign(campaign, out, args.scheduler, args.workers, args.resume,
                                     progress=not args.no_progress, only=set(args.only) if args.only else None,
                                     fmu_path=fmu)
    from .report import write_report

    rows = [r for r in rows if r["run_id"] in {x["run_id"] for x in runs}]
    report = write_report(campaign, Store(out), rows)
    passed = sum(r["passed"] for r in rows)
    print(f"{passed}/{len(rows)} runs passed; table {out / 'results.parquet'}, report {report}")
    if interrupted:
        print(f"mavbridge campaign: interrupted: {len(rows)} of {len(runs)} runs on disk; run again with --resume",
              file=sys.stderr)
        return 130
    return 0 if passed == len(rows) == len(runs) else 1
