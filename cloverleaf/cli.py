"""The `cloverleaf` command line.

argparse only lives here; each sub-command calls one function of the package with a
typed configuration, so the same behaviour is reachable from Python and from tests.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
from pathlib import Path
from typing import Any, Sequence

from cloverleaf.scenario import SCHEMES, ScenarioError, load_scenario

log = logging.getLogger("cloverleaf")


def _setup_logging(level: str) -> None:
    logging.basicConfig(
        level=getattr(logging, level.upper()),
        format="%(asctime)s %(levelname)-7s %(name)s: %(message)s",
        datefmt="%H:%M:%S",
        stream=sys.stderr,
    )


def format_summary(summary: dict[str, Any]) -> str:
    """A human-readable table of the SPEC §7 figures."""

    def f(v: Any, fmt: str = ".3f") -> str:
        return "—" if v is None else format(v, fmt)

    sm = summary["solve_ms"]
    lines = [
        f"scenario {summary['scenario']}  scheme {summary['scheme']}  {summary['duration_s']:g} s simulated"
        f" in {summary['wall_s']:.1f} s wall",
        f"  coverage {f(summary['coverage'])}   overlap {f(summary['overlap'])}   first sight "
        f"{f(summary['first_sight_s'], '.1f')} s   max range {f(summary['max_range_m'], '.0f')} m",
        f"  replans {summary['replans']}   failed solves {summary['failed_solves']}   fallbacks "
        f"{summary.get('fallbacks', 0)}   solve ms median {f(sm['median'], '.2f')} p95 {f(sm['p95'], '.2f')}"
        f" max {f(sm['max'], '.2f')}",
        f"  {'vehicle':<10}{'coverage':>10}{'first s':>9}{'max m':>8}{'replans':>9}{'failed':>8}{'med ms':>8}",
    ]
    for vid, pv in summary["per_vehicle"].items():
        lines.append(
            f"  {vid:<10}{f(pv['coverage']):>10}{f(pv['first_sight_s'], '.1f'):>9}"
            f"{f(pv['max_range_m'], '.0f'):>8}{pv['replans']:>9}{pv['failed_solves']:>8}"
            f"{f(pv['solve_ms']['median'], '.2f'):>8}"
        )
    if "window" in summary:
        w = summary["window"]
        lines.append(f"  window {w['from_s']:g}–{w['to_s']:g} s: coverage {w['coverage']:.3f} overlap {w['overlap']:.3f}")
    return "\n".join(lines)


def _window(text: str) -> tuple[float, float]:
    try:
        a, b = (float(x) for x in text.split(":"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"window must be A:B in seconds, got {text!r}") from None
    if b <= a:
        raise argparse.ArgumentTypeError(f"window end must be after its start, got {text!r}")
    return a, b


def cmd_run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from sim.closed_loop import run_closed_loop, summarize

    scenario = load_scenario(args.scenario)
    if args.scheme:
        scenario = scenario.with_scheme(args.scheme)
    log.info("running %s: %d vehicle(s), %g s, scheme %s", scenario.name, len(scenario.vehicles),
             scenario.duration_s, scenario.planner.scheme)
    with tqdm(total=scenario.duration_s, unit="sim s", disable=args.quiet, file=sys.stderr,
              bar_format="{l_bar}{bar}| {n:.0f}/{total:.0f} sim s [{elapsed}<{remaining}]") as bar:
        record = run_closed_loop(scenario, progress=lambda t: bar.update(min(t, bar.total) - bar.n))
    summary = summarize(record, window=args.window)
    print(format_summary(summary))
    if args.json:
        Path(args.json).write_text(json.dumps(summary, indent=2) + "\n")
        log.info("wrote %s", args.json)
    if args.plot:
        from sim.plot import plot_run

        plot_run(record, args.plot, summary=summary)
        log.info("wrote %s", args.plot)
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="cloverleaf",
        description="Distributed DCNLP path planning for camera-carrying fixed-wing UAVs.",
    )
    parser.add_argument("--log-level", default="info", choices=["debug", "info", "warning", "error"])
    sub = parser.add_subparsers(dest="command", required=True)

    run = sub.add_parser("run", help="fly a scenario with every agent and the simulator in one process (lockstep)")
    run.add_argument("scenario", help="scenario TOML file (see scenarios/)")
    run.add_argument("--scheme", choices=SCHEMES, help="override the scenario's coordination scheme")
    run.add_argument("--json", metavar="FILE", help="write the summary figures as JSON")
    run.add_argument("--plot", metavar="FILE.png", help="draw paths, footprints and the view timeline")
    run.add_argument("--window", type=_window, metavar="A:B", help="also report coverage over mission time A..B s")
    run.add_argument("--quiet", action="store_true", help="no progress bar")
    run.set_defaults(func=cmd_run)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    _setup_logging(args.log_level)
    try:
        return int(args.func(args))
    except ScenarioError as exc:
        print(f"cloverleaf: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("cloverleaf: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
