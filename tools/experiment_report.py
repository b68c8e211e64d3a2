"""What ``pshal report`` computes and prints: the paper's Tables 1–3 beside ours, and the
test behind each of the paper's claims (definitions: :mod:`tools.experiment_stats`).

    data = load(["results/"])            # runs grouped by condition
    result = analyse(data, block=10)     # tables, stop-rates, policies, claims (JSON-able)
    render(result, stdout_console())
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from rich.console import Console
from rich.table import Table

from pshal.hal.errors import PshalError
from pshal.tools import experiment_stats as st
from pshal.tools.experiment_store import CONDITIONS, find_runs

TITLES = {"none": "Table 1 — no communication",
          "ebe": "Table 2 — expressed behaviour evaluation (EBE)",
          "imitation": "Table 3 — imitation"}


def load(dirs: list[str]) -> dict[str, list[st.RunData]]:
    by_condition: dict[str, list[st.RunData]] = {}
    for d in dirs:
        path = Path(d)
        if not path.exists():
            raise PshalError(f"DIR: {d!r} does not exist")
        if not path.is_dir():
            raise PshalError(f"DIR: {d!r} is a file; expected the folder of pshal "
                             "experiment --out (or of one of its runs)")
        for r in find_runs(path):
            by_condition.setdefault(r.condition, []).append(st.load_run(r))
    if not by_condition:
        raise PshalError(f"no results of pshal experiment under {', '.join(map(repr, dirs))} "
                         "(no run folder with a config.json)")
    return {c: by_condition[c] for c in CONDITIONS if c in by_condition}


def analyse(data: dict[str, list[st.RunData]], block: int) -> dict[str, Any]:
    out: dict[str, Any] = {"block": block, "target_block": 5 * block, "conditions": {}}
    for cond, runs in data.items():
        rows = []
        for k in st.TRAVERSAL_ROWS:
            trav = st.traversal_block(runs, k, block)[0]
            targ = st.target_block(runs, 5 * k, block)[0]
            if trav.size == 0 and targ.size == 0:
                continue
            ti, si, ni = st.mean_sd(trav)
            tg, sg, ng = st.mean_sd(targ)
            paper = st.PAPER.get(cond, {})
            rows.append({"t_i": k, "T_i": ti, "s_i": si, "n_i": ni, "t_g": 5 * k, "T_g": tg,
                         "s_g": sg, "n_g": ng,
                         "paper_T_i": paper.get("traversal", {}).get(k, (math.nan,))[0],
                         "paper_s_i": paper.get("traversal", {}).get(k, (0, math.nan))[1],
                         "paper_T_g": paper.get("target", {}).get(5 * k, (math.nan,))[0],
                         "paper_s_g": paper.get("target", {}).get(5 * k, (0, math.nan))[1],
                         "T_i_over_5": ti / 5.0})
        rates = st.stop_rates(runs)
        out["conditions"][cond] = {
            "runs": len(runs),
            "complete": sum(bool(r.summary.get("complete")) for r in runs),
            "stalled": sum(r.summary.get("ended") == "stalled" for r in runs),
            "robots": max((len(r.traversals) for r in runs), default=0),
            "rows": rows,
            "stop_rates": {k: _summ(st.finite(v)) for k, v in rates.items()},
            "composition": st.composition(runs),
            "lanes": _lanes(runs),
            "wall_s": sum(r.summary.get("wall_s", 0.0) for r in runs),
            "sim_s": sum(r.summary.get("sim_s", 0.0) for r in runs),
        }
    out["claims"] = with_holm(claims(data, block))
    out["agreement"] = agreement_rows(data, block)
    return out


def with_holm(found: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Each claim with ``p_holm`` (Holm's step-down adjustment over every claim tested here,
    so that testing many claims at once does not make some "significant" by chance) and its
    verdict at that p (``reproduced_holm``; None where the plain verdict is not judged)."""
    adjusted = st.holm([c["test"]["p"] for c in found])
    for c, p in zip(found, adjusted, strict=True):
        c["p_holm"] = p
        if c["reproduced"] is None or not math.isfinite(p):
            c["reproduced_holm"] = None
        else:
            c["reproduced_holm"] = (p < c["level"]) == c["expect"]
    return found


def _lanes(runs: list[st.RunData]) -> dict[str, float]:
    """Mean over runs of :func:`~tools.experiment_stats.lane_shares` (empty: no occupancy)."""
    shares = [x for r in runs if (x := st.lane_shares(r)) is not None]
    if not shares:
        return {}
    return {k: float(np.mean([x[k] for x in shares])) for k in shares[0]}


def _summ(v: np.ndarray) -> dict[str, float]:
    m, s, n = st.mean_sd(v)
    return {"mean": m, "sd": s, "n": n}


def _claim(text: str, samples: str, a: np.ndarray, b: np.ndarray, alternative: str,
           level: float = 0.05, runs_a: np.ndarray | None = None,
           runs_b: np.ndarray | None = None, expect: bool = True,
           reaching: Sequence[tuple[int, int]] = ()) -> dict[str, Any]:
    """A claim's test. ``reaching``: for each sample, (robots or runs that got that far, of
    how many). If any fell short — a stalled robot never finished its traversal — the sample
    holds only the survivors, biased toward the fast, so the claim is tested but not judged."""
    test = st.welch(a, b, alternative)
    by_run = st.welch(runs_a, runs_b, alternative) if runs_a is not None and \
        runs_b is not None else None
    significant = bool(test.p < level) if math.isfinite(test.p) else None
    holds = None if significant is None else (significant == expect)
    short = [(n, of) for n, of in reaching if n < of]
    if short:
        holds = None
        samples += "; survivors only (" + ", ".join(f"{n} of {of}" for n, of in short) + \
            " got there): not judged"
    return {"claim": text, "samples": samples, "mean_a": float(np.mean(a)) if a.size else None,
            "mean_b": float(np.mean(b)) if b.size else None, "test": test.as_dict(),
            "test_by_run": None if by_run is None else by_run.as_dict(), "level": level,
            "significant": significant, "reproduced": holds, "expect": expect,
            "survivors_only": bool(short)}


def claims(data: dict[str, list[st.RunData]], block: int) -> list[dict[str, Any]]:
    out: list[dict[str, Any]] = []
    for cond, runs in data.items():
        # The last row some robots reached (frozen or capped runs contribute what they have;
        # n in the test says how many traversals were pooled).
        reached = max((r.size for run in runs for r in run.traversals), default=0)
        # Runs asked for fewer than 200 traversals are judged at what they were asked for
        # (robots that got there first go on working, so some pass it).
        asked = max((int(run.config.get("traversals") or 0) for run in runs), default=0)
        if 0 < asked < reached:
            reached = asked
        final = 200 if reached >= 200 else (reached // block) * block
        if final >= 2 * block:
            a, ar = st.traversal_block(runs, final, block)
            b, br = st.traversal_block(runs, 0, block)
            c = _claim(f"{cond}: traversal time at {final} < initial random policy",
                       f"pooled traversal times, block {final - block + 1}–{final} vs 1–{block}"
                       f" (robots × runs reaching it)", a, b, "less", runs_a=ar, runs_b=br,
                       reaching=[st.traversals_reaching(runs, final, block)])
            c["ratio_final_initial"] = _ratio(c)
            c["paper_ratio"] = 524.8 / 1112.5
            out.append(c)
            intervals = max(run.target_times.size for run in runs)
            final_g = min(5 * final, (intervals // (5 * block)) * 5 * block)
            ga, gar = st.target_block(runs, final_g, block)
            gb, gbr = st.target_block(runs, 0, block)
            c = _claim(f"{cond}: target time at {final_g} < initial",
                       f"pooled target times, block of {5 * block} ending at interval "
                       f"{final_g} vs the first {5 * block} (runs reaching it)", ga, gb, "less",
                       runs_a=gar, runs_b=gbr,
                       reaching=[st.targets_reaching(runs, final_g, block)])
            c["ratio_final_initial"] = _ratio(c)
            c["paper_ratio"] = 100.0 / 245.2
            out.append(c)
    base = data.get("none")
    if base:
        for cond in ("ebe", "imitation"):
            if not data.get(cond):
                continue
            runs = data[cond]
            for k in (25, 50, 75, 100):
                a, ar = st.traversal_block(runs, k, block)
                b, br = st.traversal_block(base, k, block)
                if a.size == 0 or b.size == 0:
                    continue
                expect = k < 100
                text = (f"{cond}: faster than none at traversal {k}" if expect else
                        f"{cond}: none has caught up by traversal {k} (no significant "
                        "difference)")
                out.append(_claim(text, f"pooled traversal times, block {k - block + 1}–{k}"
                                  if k >= block else "first block", a, b,
                                  "less" if expect else "two-sided", runs_a=ar, runs_b=br,
                                  expect=expect,
                                  reaching=[st.traversals_reaching(runs, k, block),
                                            st.traversals_reaching(base, k, block)]))
            for k in (25, 50, 75):
                out.append(_sooner_claim(cond, runs, base, k))
            for k in (125, 250, 375):
                a, ar = st.target_block(runs, k, block)
                b, br = st.target_block(base, k, block)
                if a.size == 0 or b.size == 0:
                    continue
                for level in (0.10, 0.05):
                    out.append(_claim(f"{cond}: target time below none at arrival {k} "
                                      f"({100 * (1 - level):.0f} %)",
                                      f"pooled target times, block of {5 * block} ending at "
                                      f"{k}", a, b, "less", level=level, runs_a=ar,
                                      runs_b=br,
                                      reaching=[st.targets_reaching(runs, k, block),
                                                st.targets_reaching(base, k, block)]))
    out.extend(_policy_claims(data))
    for cond, runs in data.items():
        rates = st.stop_rates(runs)
        yellow = st.finite(rates["yellow"])
        for other in ("robot, no yellow", "red, no yellow", "green, no yellow"):
            out.append(_claim(f"{cond}: stop-rate yellow < {other}",
                              "one stop-rate per Q-table (robot × run), visited states only",
                              yellow, st.finite(rates[other]), "less"))
    none_rates = st.stop_rates(base)["robot visible"] if base else None
    for cond in ("ebe", "imitation"):
        if none_rates is None or not data.get(cond):
            continue
        visible = st.stop_rates(data[cond])["robot visible"]
        out.append(_claim(f"{cond}: stopping more pronounced than none (stop-rate over the "
                          "states with a robot visible)",
                          "one stop-rate per Q-table (robot × run), visited states only",
                          st.finite(visible), st.finite(none_rates), "greater"))
    return out


#: The paper pools each table row over 5 runs × 5 robots; we take its n to be 25 (one value
#: per robot and run; the paper does not say whether a row averages a window).
PAPER_ROW_N = 25


def _policy_claims(data: dict[str, list[st.RunData]]) -> list[dict[str, Any]]:
    """"Policies dominated by the direct target approach, with significant portions of
    wall-following" — per Q-table shares of visited states by best action: direct above
    wall-following and above stop (paired), wall-following above 10 % (one-sample)."""
    out = []
    for cond, runs in data.items():
        shares = st.composition_per_table(runs)
        if shares.shape[0] < 2:
            continue
        stop, wall, direct = shares[:, 0], shares[:, 1], shares[:, 2]
        for text, test, a, b in (
                ("direct approach dominates: above wall-following",
                 st.paired_greater(direct, wall), direct, wall),
                ("direct approach dominates: above stop", st.paired_greater(direct, stop),
                 direct, stop),
                ("a significant share of wall-following (above 10 % of visited states)",
                 st.above(wall, 0.10), wall, np.array([0.10]))):
            c = _tested(f"{cond}: {text}", "per Q-table shares of visited states by "
                        "best action (robot × run)", a, b, test)
            c["test"]["test"] = "one-sample t" if b.size == 1 else "paired t"
            out.append(c)
    return out


def _tested(text: str, samples: str, a: np.ndarray, b: np.ndarray, test: st.Welch,
            level: float = 0.05, expect: bool = True) -> dict[str, Any]:
    significant = bool(test.p < level) if math.isfinite(test.p) else None
    return {"claim": text, "samples": samples,
            "mean_a": float(np.mean(a)) if a.size else None,
            "mean_b": float(np.mean(b)) if b.size else None, "test": test.as_dict(),
            "test_by_run": None, "level": level, "significant": significant,
            "reproduced": None if significant is None else significant == expect,
            "expect": expect, "survivors_only": False}


def agreement_rows(data: dict[str, list[st.RunData]], block: int) -> list[dict[str, Any]]:
    """Each of the paper's table values beside ours: a two-sided Welch test from the
    paper's mean, s.d. and n (:data:`PAPER_ROW_N`); "agrees" when not significantly
    different at 5 %, which with our pooled n is a real test only where the means are close.
    Also T_g ≈ T_i / 5 at matched horizons (within 20 %)."""
    rows = []
    for cond, runs in data.items():
        paper = st.PAPER.get(cond, {})
        for k in st.TRAVERSAL_ROWS:
            for kind, index, sample in (
                    ("traversal", k, st.traversal_block(runs, k, block)[0]),
                    ("target", 5 * k, st.target_block(runs, 5 * k, block)[0])):
                ref = paper.get(kind, {}).get(index)
                if ref is None or sample.size == 0:
                    continue
                test = st.agreement(sample, ref[0], ref[1], PAPER_ROW_N)
                rows.append({"condition": cond, "kind": kind, "index": index,
                             "paper": ref[0], "ours": float(sample.mean()), "n": int(sample.size),
                             "p": test.p, "agrees": None if not math.isfinite(test.p)
                             else bool(test.p >= 0.05)})
            ti = st.traversal_block(runs, k, block)[0]
            tg = st.target_block(runs, 5 * k, block)[0]
            if ti.size and tg.size:
                ratio = float(tg.mean()) / (float(ti.mean()) / 5.0)
                rows.append({"condition": cond, "kind": "T_g / (T_i / 5)", "index": k,
                             "paper": 1.0, "ours": ratio, "n": int(tg.size), "p": None,
                             "agrees": abs(ratio - 1.0) <= 0.2})
    return rows


def _sooner_claim(cond: str, runs: list[st.RunData], base: list[st.RunData],
                  k: int) -> dict[str, Any]:
    """The convergence claim without survivorship: every robot's time to make ``k``
    traversals, robots that never got there censored at their run's end (log-rank)."""
    a, b = st.time_to_traversals(runs, k), st.time_to_traversals(base, k)
    p = st.logrank_sooner(a, b)
    significant = bool(p < 0.05) if math.isfinite(p) else None
    return {"claim": f"{cond}: reaches traversal {k} sooner than none (log-rank)",
            "samples": f"each robot's tick of its {k}th arrival, robots that never got there "
                       f"censored at their run's end ({a.censored.size} vs {b.censored.size} "
                       "censored); means column: Kaplan–Meier median ticks",
            "mean_a": a.median(), "mean_b": b.median(),
            "test": {"p": p, "n_a": int(a.reached.size + a.censored.size),
                     "n_b": int(b.reached.size + b.censored.size), "alternative": "greater",
                     "test": "logrank"},
            "test_by_run": None, "level": 0.05, "significant": significant,
            "reproduced": significant, "expect": True, "survivors_only": False}


def _ratio(c: dict[str, Any]) -> float | None:
    a, b = c["mean_a"], c["mean_b"]
    return a / b if a is not None and b else None


# -- rendering ------------------------------------------------------------------------------

def _f(v: Any, digits: int = 1) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "–"
    if isinstance(v, float):
        return f"{v:.{digits}f}"
    return str(v)


def render(result: dict[str, Any], console: Console) -> None:
    block = result["block"]
    for cond, c in result["conditions"].items():
        t = Table(title=f"{TITLES.get(cond, cond)} — ours beside the paper's (ticks); block "
                        f"{block} traversals / {5 * block} target times; {c['runs']} run(s) "
                        f"× {c['robots']} robots; n_i: traversal times pooled")
        for col in ("t_i", "T_i", "s_i", "n_i", "paper T_i", "paper s_i", "t_g", "T_g", "s_g",
                    "paper T_g", "paper s_g", "T_i/5"):
            # fold, never "…": a number too wide for a terminal wraps, it is not cut
            t.add_column(col, justify="right", overflow="fold")
        for r in c["rows"]:
            t.add_row(str(r["t_i"]), _f(r["T_i"]), _f(r["s_i"]), str(r["n_i"]), _f(r["paper_T_i"]),
                      _f(r["paper_s_i"]), str(r["t_g"]), _f(r["T_g"]), _f(r["s_g"]),
                      _f(r["paper_T_g"]), _f(r["paper_s_g"]), _f(r["T_i_over_5"]))
        console.print(t)
        comp = ", ".join(f"{k} {100 * v:.0f} %" for k, v in c["composition"].items()
                         if math.isfinite(v))
        rates = "; ".join(f"{k} {_f(v['mean'], 2)} (n={v['n']})"
                          for k, v in c["stop_rates"].items())
        console.print(f"  policy (best action, visited states): {comp}")
        console.print(f"  stop-rates: {rates}")
        if c.get("lanes"):
            console.print("  where they drove, away from the beacons (ground truth): " +
                          ", ".join(f"{k} {100 * v:.0f} %" for k, v in c["lanes"].items()))
        stalled = f" ({c['stalled']} stalled: a robot froze)" if c["stalled"] else ""
        console.print(f"  {c['complete']}/{c['runs']} runs complete{stalled}; "
                      f"{c['sim_s']:,.0f} s "
                      f"simulated in {c['wall_s']:,.0f} s of worker wall time")
    t = Table(title="Claims (Welch's t-test unless the samples say otherwise; p for the "
                    "stated direction; 'by run' uses per-run block means; Holm: the verdict "
                    "at Holm's adjusted p over every claim of this report)")
    for col in ("claim", "samples", "means (a vs b)", "p", "p by run", "p Holm", "verdict",
                "Holm"):
        t.add_column(col, overflow="fold")
    for c in result["claims"]:
        p = c["test"]["p"]
        pr = c["test_by_run"]["p"] if c["test_by_run"] else None
        verdicts = {True: "[green]reproduced", False: "[red]not reproduced", None: "–"}
        verdict = verdicts[c["reproduced"]]
        holm = verdicts[c.get("reproduced_holm")]
        means = f"{_f(c['mean_a'], 2)} vs {_f(c['mean_b'], 2)}"
        if c.get("ratio_final_initial") is not None:
            means += (f" (ratio {c['ratio_final_initial']:.2f}; paper "
                      f"{c['paper_ratio']:.2f})")
        t.add_row(c["claim"], c["samples"], means, _p(p), _p(pr),
                  _p(c.get("p_holm")), verdict, holm)
    console.print(t)
    _render_agreement(result.get("agreement", []), console)


def _render_agreement(rows: list[dict[str, Any]], console: Console) -> None:
    if not rows:
        return
    t = Table(title=f"The paper's numbers beside ours (two-sided Welch from the paper's mean, "
                    f"s.d. and n = {PAPER_ROW_N}; agrees: p ≥ 0.05; T_g/(T_i/5): within 20 %)")
    for col in ("condition", "value", "index", "paper", "ours", "n", "p", "agrees"):
        t.add_column(col, justify="right", overflow="fold")
    for r in rows:
        agrees = {True: "[green]yes", False: "[red]no", None: "–"}[r["agrees"]]
        t.add_row(r["condition"], r["kind"], str(r["index"]), _f(r["paper"], 2 if r["kind"]
                  .startswith("T_g /") else 1), _f(r["ours"], 2 if r["kind"].startswith("T_g /")
                  else 1), str(r["n"]), _p(r["p"]), agrees)
    console.print(t)


def _p(p: float | None) -> str:
    if p is None or not math.isfinite(p):
        return "–"
    return f"{p:.2g}"


# -- Markdown (docs/reproduction.md is written from this) -----------------------------------

def paper_says(claim: str) -> str:
    """What the paper reports for a claim of :func:`claims` (its numbers where it gives any)."""
    import re

    paper = st.PAPER
    if m := re.match(r"(\w+): (traversal|target) time at (\d+) < initial", claim):
        cond, kind, k = m.group(1), m.group(2), int(m.group(3))
        rows = paper.get(cond, {}).get(kind, {})
        if k in rows and 0 in rows:
            return (f"{rows[k][0]:g} vs {rows[0][0]:g} (ratio {rows[k][0] / rows[0][0]:.2f}), "
                    "significant")
        return "significantly lower than the initial random policy"
    if m := re.match(r"(\w+): faster than none at traversal (\d+)", claim):
        cond, k = m.group(1), int(m.group(2))
        return (f"{paper[cond]['traversal'][k][0]:g} vs {paper['none']['traversal'][k][0]:g}, "
                "significant at 95 %")
    if m := re.match(r"(\w+): none has caught up by traversal (\d+)", claim):
        cond, k = m.group(1), int(m.group(2))
        return (f"{paper[cond]['traversal'][k][0]:g} vs {paper['none']['traversal'][k][0]:g}, "
                "no communication has caught up")
    if "sooner than none (log-rank)" in claim:
        return "(the claim above without survivorship: robots that froze count)"
    if m := re.match(r"(\w+): target time below none at arrival (\d+) \((\d+) %\)", claim):
        cond, k, level = m.group(1), int(m.group(2)), int(m.group(3))
        holds = level == 90 or k in (125, 375)
        return (f"{paper[cond]['target'][k][0]:g} vs {paper['none']['target'][k][0]:g}; "
                + ("significant" if holds else "not significant") + f" at {level} %")
    if "stop-rate yellow" in claim:
        return "significantly lower (no numbers given)"
    if "direct approach dominates" in claim or "share of wall-following" in claim:
        return "dominated by direct approach, significant portions of wall-following"
    if "stopping more pronounced" in claim:
        return "more pronounced with communication (no numbers given)"
    return ""


def _md(v: Any, digits: int = 1) -> str:
    return _f(v, digits).replace("|", "\\|")


def render_markdown(result: dict[str, Any]) -> str:
    """Tables 1–3, the claims (paper, ours, test, verdict) and the paper's numbers beside
    ours, as Markdown."""
    block = result["block"]
    lines: list[str] = []
    for cond, c in result["conditions"].items():
        lines += [f"### {TITLES.get(cond, cond)}", "",
                  f"{c['runs']} run(s) × {c['robots']} robots, {c['complete']} complete, "
                  f"{c['stalled']} stalled; block {block} traversals / {5 * block} target "
                  "times; ticks.", "",
                  "| t_i | T_i | s_i | n_i | paper T_i | paper s_i | t_g | T_g | s_g | "
                  "paper T_g | paper s_g | T_i/5 |",
                  "|---|---|---|---|---|---|---|---|---|---|---|---|"]
        for r in c["rows"]:
            lines.append("| " + " | ".join([
                str(r["t_i"]), _md(r["T_i"]), _md(r["s_i"]), str(r["n_i"]), _md(r["paper_T_i"]),
                _md(r["paper_s_i"]), str(r["t_g"]), _md(r["T_g"]), _md(r["s_g"]),
                _md(r["paper_T_g"]), _md(r["paper_s_g"]), _md(r["T_i_over_5"])]) + " |")
        comp = ", ".join(f"{k} {100 * v:.0f} %" for k, v in c["composition"].items()
                         if math.isfinite(v))
        rates = "; ".join(f"{k} {_f(v['mean'], 2)}" for k, v in c["stop_rates"].items())
        lines += ["", f"Best action over visited states: {comp}. Stop-rates: {rates}."]
        if c.get("lanes"):
            lines.append("Away from the beacons, time spent: " + ", ".join(
                f"{k} {100 * v:.0f} %" for k, v in c["lanes"].items()) + ".")
        lines.append("")
    lines += ["### The claims", "",
              "Each row: the paper's number or statement, ours, the test (p for the claim's "
              "direction), Holm's adjusted p over every claim here, and the verdict at it "
              "(the plain verdict in brackets where it differs).", "",
              "| claim | paper | ours | test | p | p Holm | verdict |",
              "|---|---|---|---|---|---|---|"]
    names = {True: "**reproduced**", False: "not reproduced", None: "not judged"}
    for c in result["claims"]:
        ours = f"{_md(c['mean_a'], 2)} vs {_md(c['mean_b'], 2)}"
        if c.get("ratio_final_initial") is not None:
            ours += f" (ratio {c['ratio_final_initial']:.2f})"
        test = c["test"]
        kind = test.get("test", "Welch")
        n = f"n = {test.get('n_a')}" + (f" / {test.get('n_b')}" if test.get("n_b") else "")
        verdict = names[c.get("reproduced_holm")]
        if c.get("reproduced_holm") != c["reproduced"]:
            verdict += f" ({names[c['reproduced']]} before Holm)"
        lines.append(f"| {c['claim']} | {paper_says(c['claim'])} | {ours} | {kind}, "
                     f"{test.get('alternative')}, {n} | {_p(test['p'])} | "
                     f"{_p(c.get('p_holm'))} | {verdict} |")
    lines += ["", "### The paper's numbers beside ours", "",
              f"Two-sided Welch test from the paper's mean, s.d. and n = {PAPER_ROW_N}; "
              "agrees: p ≥ 0.05. T_g / (T_i / 5): agrees within 20 %.", "",
              "| condition | value | index | paper | ours | n | p | agrees |",
              "|---|---|---|---|---|---|---|---|"]
    for r in result.get("agreement", []):
        digits = 2 if r["kind"].startswith("T_g /") else 1
        agrees = {True: "yes", False: "**no**", None: "–"}[r["agrees"]]
        lines.append(f"| {r['condition']} | {r['kind']} | {r['index']} | "
                     f"{_md(r['paper'], digits)} | {_md(r['ours'], digits)} | {r['n']} | "
                     f"{_p(r['p'])} | {agrees} |")
    return "\n".join(lines) + "\n"
