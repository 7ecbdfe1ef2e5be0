"""The result of ``cosim bench`` as the Markdown table docs/results.md shows ("Performance: cosim bench")."""

from __future__ import annotations

from typing import Any


def table(r: dict[str, Any]) -> str:
    """The result as the Markdown table docs/results.md shows."""
    m = r["machine"]
    lines = [
        f"cosim bench ({r['mode']}), scenario {r['scenario']}: {r['obstacles']} obstacles ({r['moving']} moving), "
        f"{r['rays']} rays, dt {r['control_dt_s']:g} s, controller {r['controller']}",
        f"machine: {m['cpu']}, {m['cores']} cores, load {m['load_avg_1m']} (1 min) at the start, Python {m['python']}",
        "",
        "| measure | value | target |",
        "| --- | --- | --- |",
    ]

    def row(label: str, key: str, fmt: str, target: str = "") -> None:
        lines.append(f"| {label} | {format(r[key], fmt)} | {target} |")

    row("zenoh round trip, median [us]", "zenoh_rtt_us", ".0f")
    row("zenoh round trip, p99 [us]", "zenoh_rtt_p99_us", ".0f")
    row("TCP round trip, median [us]", "tcp_rtt_us", ".0f")
    row("in-process step (plant + act) [us]", "inproc_step_us", ".0f")
    row("plant step [us]", "plant_step_us", ".0f", f"<= 2.5 x ray batch = {2.5 * r['ray_batch_us']:.0f}")
    for label, key in (("rays (read)", "rays_us"), ("rayTestBatch alone", "ray_batch_us"),
                       ("physics substeps", "physics_us"), ("movers", "movers_us"),
                       ("clearance", "clearance_us"), ("referee, tracking, records", "referee_us")):
        if key in r:
            row(f"- {label} [us]", key, ".0f")
    row("act (fnn_flc) [us]", "act_us", ".0f", "< 100")
    row("codec obs + cmd [us]", "codec_us", ".0f")
    row("co-simulation step (cosim run) [us]", "cosim_step_us", ".0f")
    row("co-sim rate / in-process rate", "cosim_over_inproc", ".2f")
    row("bus overhead / zenoh round trip", "bus_overhead_ratio", ".2f", "<= 1.3")
    row("start-up to first observation [s]", "startup_s", ".2f", "< 0.8")
    row("episode overhead in a batch [ms]", "episode_overhead_ms", ".0f", "< 50")
    row(f"batch speed-up, 2 workers ({r['batch_episodes']} episodes, steady state)", "batch_speedup_2", ".2f",
        ">= 1.7")
    if "batch_wall_speedup_2" in r:
        row("- the same by wall time (start-up and tail included)", "batch_wall_speedup_2", ".2f")
    lines += ["", "| scaling | obstacles | rays | in-process step [us] | plant [us] | act [us] | co-sim step [us] |",
              "| --- | --- | --- | --- | --- | --- | --- |"]
    for s in r["scaling"]:
        cosim = f"{s['cosim_step_us']:.0f}" if "cosim_step_us" in s else "-"
        lines.append(f"| {s['axis']} | {s['obstacles']} | {s['rays']} | {s['inproc_step_us']:.0f} | "
                     f"{s['plant_step_us']:.0f} | {s['act_us']:.0f} | {cosim} |")
    return "\n".join(lines)
