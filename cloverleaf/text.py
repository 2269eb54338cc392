"""Run summaries as people read them: the docs/design.md §7 table and the membership changes."""

from __future__ import annotations

from typing import Any

from cloverleaf.sim.reporting.estimation import estimation_text


def simulated(summary: dict[str, Any]) -> str:
    """"100 s simulated", or where an interrupted record stops: "interrupted at 19.2 s of 100 s (why)"."""
    cut = summary.get("interrupted")
    if cut:
        return f"interrupted at {cut['at_s']:g} s of {cut['of_s']:g} s ({cut['why']}), simulated"
    return f"{summary['duration_s']:g} s simulated"


def format_summary(summary: dict[str, Any]) -> str:
    """A human-readable table of the docs/design.md §7 figures."""

    def f(v: Any, fmt: str = ".3f") -> str:
        return "—" if v is None else format(v, fmt)

    sm = summary["solve_ms"]
    lines = [
        f"scenario {summary['scenario']}  scheme {summary['scheme']}  {simulated(summary)} in {summary['wall_s']:.1f} s"
        " wall",
        f"  coverage {f(summary['coverage'])}   overlap {f(summary['overlap'])}   first sight "
        f"{f(summary['first_sight_s'], '.1f')} s   max range {f(summary['max_range_m'], '.0f')} m",
        f"  replans {summary['replans']}   failed solves {summary['failed_solves']}   fallbacks "
        f"{summary.get('fallbacks', 0)} (+{summary.get('safe_loiters', 0)} loiter, "
        f"{summary.get('unconverged', 0)} unconverged)   solve ms median {f(sm['median'], '.2f')}"
        f" p95 {f(sm['p95'], '.2f')} max {f(sm['max'], '.2f')}",
        f"  {'vehicle':<10}{'coverage':>10}{'first s':>9}{'max m':>8}{'replans':>9}{'failed':>8}{'med ms':>8}",
    ]
    if "clip_count" in summary:
        c = summary["clip_count"]
        lines.insert(3, f"  clipped: speed {c['speed']} steps, commands {c['command']}, bank {c['bank']}, "
                        f"bank rate {c['bank_rate']} steps")
    if len(summary.get("targets", {})) > 1:
        lines.insert(2, f"  worst-served target coverage {f(summary['coverage_min'])} (mean over targets above)")
        lines.insert(3, f"  {'target':<10}{'coverage':>10}{'overlap':>9}{'first s':>9}{'max m':>8}")
        for k, (tid, tf) in enumerate(summary["targets"].items()):
            lines.insert(4 + k, f"  {tid:<10}{f(tf['coverage']):>10}{f(tf['overlap']):>9}"
                                f"{f(tf['first_sight_s'], '.1f'):>9}{f(tf['max_range_m'], '.0f'):>8}")
    for vid, pv in summary["per_vehicle"].items():
        lines.append(
            f"  {vid:<10}{f(pv['coverage']):>10}{f(pv['first_sight_s'], '.1f'):>9}"
            f"{f(pv['max_range_m'], '.0f'):>8}{pv['replans']:>9}{pv['failed_solves']:>8}"
            f"{f(pv['solve_ms']['median'], '.2f'):>8}"
        )
    if "window" in summary:
        w = summary["window"]
        lines.append(f"  window {w['from_s']:g}–{w['to_s']:g} s: coverage {w['coverage']:.3f}"
                     f" overlap {w['overlap']:.3f}")
        if len(w.get("targets", {})) > 1:
            lines += [f"    {tid}: coverage {tw['coverage']:.3f} overlap {tw['overlap']:.3f}"
                      for tid, tw in w["targets"].items()]
    lines += estimation_text(summary)
    lines += refused_lines(summary.get("refused"))
    lines += [f"  {vid} autopilot commands: sent {c.get('sent', 0)}, acked {c.get('acked', 0)}, refused "
              f"{c.get('refused', 0)}, unanswered {c.get('unanswered', 0)}"
              for vid, c in summary.get("commands", {}).items()]
    lines += [f"  {vid} camera mount: ROI sent {c['roi_sent']}, not sent (beyond the fence) {c.get('roi_refused', 0)}, "
              f"attitude reports {c.get('gimbal_reports', 0)} ({c.get('gimbal_bad', 0)} dropped)"
              + (f", yielded to a ground station {c['gimbal_yielded']}" if c.get("gimbal_yielded") else "")
              for vid, c in summary.get("commands", {}).items() if "roi_sent" in c]
    lines += _vehicle_lines(summary.get("mesh", {}))
    return "\n".join(lines)


def refused_lines(refused: dict[str, dict[str, int]] | None) -> list[str]:
    """What each process dropped, by reason (a launch's; a one-process run has no mesh)."""
    if refused is None:
        return []
    total = {who: sum(r.values()) for who, r in refused.items()}
    out = ["  dropped messages: " + ", ".join(f"{who} {n}" for who, n in total.items())]
    for who, reasons in refused.items():
        if reasons:
            ranked = sorted(reasons.items(), key=lambda r: -r[1])
            out.append(f"    {who}: " + ", ".join(f"{why} {n}" for why, n in ranked))
    return out


def _vehicle_lines(mesh: dict[str, Any]) -> list[str]:
    """Flight-mode changes (who asked) and agents released or engaged again, if any."""
    out = []
    for vid, ev in mesh.get("vehicle_modes", {}).items():
        modes = ev.get("modes", [])
        if len(modes) > 1:
            out.append(f"  {vid} modes: " + ", ".join(f"{m} at {t:.1f} s (by {who})" for t, m, who in modes))
    for vid, c in mesh.get("mavlink", {}).items():  # what a signing autopilot ignored (sim.ardupilot.signing)
        if any(c.get(k, 0) for k in ("unsigned", "bad_signature", "replayed")):
            out.append(f"  {vid} signing: ignored {c.get('unsigned', 0)} unsigned, {c.get('bad_signature', 0)} "
                       f"badly signed, {c.get('replayed', 0)} replayed")
    states = [(t, a, st) for t, a, st in mesh.get("agent_states", []) if st in ("released", "planning")]
    released = {a for _, a, st in states if st == "released"}
    for a in sorted(released):
        seq, seen = [], False
        for t, b, st in states:
            if b == a and st == "released":
                seen = True
                seq.append(f"released at {t:.1f} s")
            elif b == a and seen:
                seq.append(f"engaged again at {t:.1f} s")
        out.append(f"  {a}: " + ", ".join(seq))
    return out


def membership_summary(observed: list[dict[str, Any]], faults: list[dict[str, Any]],
                       mission_end_s: float = float("inf")) -> list[dict[str, Any]]:
    """[{t_s, agent, event, seen_by, after_s}]: each membership change each process saw;
    after_s is measured from the injected fault (or None when none was injected)."""
    out = []
    for ev in observed:
        event = "joined" if ev["alive"] else "left"
        fault = next((f for f in faults if f["agent"] == ev["agent"] and (f["kind"] == "join") == ev["alive"]), None)
        if fault is None and (ev["alive"] or ev["t_s"] >= mission_end_s - 1e-6):
            continue  # the ordinary start and end of the mission
        after = None if fault is None else round(ev["wall_s"] - fault["wall_s"], 3)
        out.append({"t_s": round(fault["t_s"] if fault else ev["t_s"], 2), "agent": ev["agent"], "event": event,
                    "seen_by": ev["observer"], "after_s": after})
    return sorted(out, key=lambda e: (e["t_s"], e["agent"], e["seen_by"]))
