"""Generated worlds (and built-in scenarios), in process, several controllers side by side.

Not a test, and not ``cosim evaluate`` (that one runs the batch machinery through the bus and is the
reported one): a quick table for development, bit for bit the same episodes as the co-simulation.
One seed is one world and its episode (the world's seed is the run's seed). Use TUNE seeds only
(0-999, ``worlds/split.py``). For each controller, family and difficulty it prints success,
collisions by kind (static / into a mover / by a mover), timeouts, the mean time to goal over the
shortest route's time at full speed (reached episodes), and the BARN-style score, success x t_opt /
clip(t, 2 t_opt, 8 t_opt), averaged. Run from the repository root:

    python bench/eval_families.py --seeds 0-9 --levels 0.25,0.5,0.75 --jobs 2 \\
        --controller default=fnn_flc --controller 'paper=fnn_flc:{"preset": "paper"}' --controller dwa=dwa

``--builtin crowd,trap_u`` runs built-in scenarios instead (seeds as given, t_opt from the path's
length). ``--wheeled`` switches the robot's dynamics. ``--no-movers`` removes every mover (the
crossing target: time to goal with movers within 20 % of the same world without). ``--json FILE``
writes every episode's row; ``--diag`` prints each failed episode's behaviour shares and where it ended.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections import Counter, defaultdict
from multiprocessing import Pool

FAMILIES = ("passage", "corridor", "doorway", "clutter", "crossing", "crowd", "trap")


def parse_controller(text: str) -> tuple[str, str, dict]:
    label, _, spec = text.partition("=")
    name, _, opts = spec.partition(":")
    return label, name, json.loads(opts) if opts else {}


def parse_seeds(text: str) -> list[int]:
    out: list[int] = []
    for part in text.split(","):
        lo, _, hi = part.partition("-")
        out += list(range(int(lo), int(hi or lo) + 1))
    return out


def _without_movers(sc):
    from bus_schemas.scenario import Scenario

    data = sc.to_dict()
    data["moving"] = []
    data["random_moving"] = {**data["random_moving"], "count": 0}
    return Scenario.from_dict(data)


def _scenario(job: dict):
    if job["family"].startswith("builtin:"):
        from bus_schemas.scenario import load

        sc = load(job["family"][8:])
        pts = sc.path.vertices
        route = sum(math.dist(a, b) for a, b in zip(pts[:-1], pts[1:], strict=True))
    else:
        import worlds

        w = worlds.generate(job["family"], job["level"], job["seed"])
        sc, route = w.scenario, w.measures.route_length_m
    if job["wheeled"]:
        sc = sc.with_overrides(robot={"dynamics": "wheeled"})
    if job["no_movers"]:
        sc = _without_movers(sc)
    return sc, route


def run_job(job: dict) -> dict:
    from controller.base import make
    from orchestrator.episode.inprocess import run_inprocess

    sc, route = _scenario(job)
    behaviours: Counter = Counter()
    last = {}
    worst = [math.inf, math.inf]  # min clearance, max |cross track|

    def on_step(step, cmd):
        rec = step.record
        if cmd is not None:
            behaviours[cmd.behaviour] += 1
        last.update(x=rec.x_m, y=rec.y_m, kind=rec.collision_kind)
        worst[0] = min(worst[0], rec.min_clearance_m)
        worst[1] = min(worst[1], -abs(rec.cross_track_m))

    end = run_inprocess(sc, job["seed"], make(job["name"], job["options"]), on_step=on_step)
    t_opt = route / sc.robot.max_v_mps
    ok = end.outcome == "reached"
    t = end.sim_time_s
    score = (t_opt / min(max(t, 2 * t_opt), 8 * t_opt)) if ok else 0.0
    total = max(sum(behaviours.values()), 1)
    return {**{k: job[k] for k in ("label", "family", "level", "seed")}, "outcome": end.outcome,
            "kind": last.get("kind"), "t_s": t, "t_opt_s": t_opt, "score": score,
            "end_xy": (round(last.get("x", 0.0), 2), round(last.get("y", 0.0), 2)),
            "min_clearance_m": worst[0], "max_cross_m": -worst[1],
            "behaviours": {b: round(n / total, 2) for b, n in behaviours.most_common()}}


def table(rows: list[dict], labels: list[str]) -> str:
    cells: dict[tuple, list[dict]] = defaultdict(list)
    for r in rows:
        cells[(r["family"], r["level"], r["label"])].append(r)
    keys = sorted({(r["family"], r["level"]) for r in rows}, key=lambda k: (FAMILIES.index(k[0])
                  if k[0] in FAMILIES else 99, k[0], k[1]))
    head = "| family | level | " + " | ".join(f"{lb}: ok / coll (s/im/bm) / to / t/t_opt / score" for lb in labels)
    lines = [head + " |", "| --- | --- |" + " --- |" * len(labels)]
    for fam, lvl in keys:
        parts = []
        for lb in labels:
            rs = cells.get((fam, lvl, lb), [])
            if not rs:
                parts.append("-")
                continue
            n = len(rs)
            ok = [r for r in rs if r["outcome"] == "reached"]
            kinds = Counter(r["kind"] for r in rs if r["outcome"] == "collision")
            to = sum(r["outcome"] in ("timeout", "aborted") for r in rs)
            ratio = sum(r["t_s"] / r["t_opt_s"] for r in ok) / len(ok) if ok else math.nan
            score = sum(r["score"] for r in rs) / n
            parts.append(f"{len(ok)}/{n} / {kinds['static']}/{kinds['into_mover']}/{kinds['by_mover']} / {to} / "
                         f"{ratio:.2f} / {score:.3f}")
        lines.append(f"| {fam} | {lvl} | " + " | ".join(parts) + " |")
    totals = []
    for lb in labels:
        rs = [r for r in rows if r["label"] == lb]
        ok = sum(r["outcome"] == "reached" for r in rs)
        totals.append(f"{ok}/{len(rs)} / score {sum(r['score'] for r in rs) / max(len(rs), 1):.3f}")
    lines.append("| all | | " + " | ".join(totals) + " |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--controller", action="append", default=[], help="label=name[:json options]")
    p.add_argument("--families", default=",".join(FAMILIES))
    p.add_argument("--builtin", default="", help="built-in scenarios instead of generated worlds (comma list)")
    p.add_argument("--levels", default="0.25,0.5,0.75")
    p.add_argument("--seeds", default="0-9")
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--wheeled", action="store_true")
    p.add_argument("--no-movers", action="store_true")
    p.add_argument("--json", default="")
    p.add_argument("--diag", action="store_true")
    args = p.parse_args(argv)
    ctrls = [parse_controller(c) for c in (args.controller or ["default=fnn_flc"])]
    seeds = parse_seeds(args.seeds)
    if args.builtin:
        cases = [(f"builtin:{b}", 0.0) for b in args.builtin.split(",")]
    else:
        cases = [(f, float(lv)) for f in args.families.split(",") for lv in args.levels.split(",")]
    if not args.builtin and any(s >= 1000 for s in seeds):
        print("warning: seeds beyond the TUNE split (0-999)", file=sys.stderr)
    jobs = [{"label": lb, "name": name, "options": opts, "family": fam, "level": lvl, "seed": s,
             "wheeled": args.wheeled, "no_movers": args.no_movers}
            for fam, lvl in cases for s in seeds for lb, name, opts in ctrls]
    rows = []
    with Pool(args.jobs) as pool:
        for i, row in enumerate(pool.imap(run_job, jobs, chunksize=1)):
            rows.append(row)
            print(f"\r{i + 1}/{len(jobs)}", end="", file=sys.stderr, flush=True)
    print(file=sys.stderr)
    print(table(rows, [c[0] for c in ctrls]))
    if args.diag:
        for r in rows:
            if r["outcome"] != "reached":
                print(r["label"], r["family"], r["level"], r["seed"], r["outcome"], r["kind"], r["end_xy"],
                      f"cross {r['max_cross_m']:.1f}", r["behaviours"])
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh)
    return 0


if __name__ == "__main__":
    sys.exit(main())
