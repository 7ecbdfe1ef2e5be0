"""The result of ``cosim bench`` as the Markdown table docs/results.md shows ("Performance: cosim bench")."""

from __future__ import annotations

from typing import Any


def _value(r: dict[str, Any], key: str, fmt: str) -> str:
    """The median, and where the result has them its spread over the blocks: ``m (min-max)``."""
    text = format(r[key], fmt)
    if f"{key}_min" in r:
        text += f" ({format(r[key + '_min'], fmt)} to {format(r[key + '_max'], fmt)})"
    return text


def table(r: dict[str, Any]) -> str:
    """The result as the Markdown table docs/results.md shows."""
    m = r["machine"]
    lines = [
        f"cosim bench ({r['mode']}), scenario {r['scenario']}: {r['obstacles']} obstacles ({r['moving']} moving), "
        f"{r['rays']} rays, dt {r['control_dt_s']:g} s, controller {r['controller']}",
        f"machine: {m['cpu']}, {m['cores']} cores, load {m['load_avg_1m']} (1 min) at the start, "
        f"{r.get('load_avg_1m_end', '?')} at the end, Python {m['python']}",
        f"medians over {r['blocks']} interleaved step blocks and {r['batch_blocks']} batch blocks "
        f"({r['batch_episodes']} episodes per batch), (min to max) over the blocks",
        "",
        "| measure | value | target |",
        "| --- | --- | --- |",
    ]

    def row(label: str, key: str, fmt: str, target: str = "") -> None:
        lines.append(f"| {label} | {_value(r, key, fmt)} | {target} |")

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
    if "act_cpu_us" in r:
        row("- its CPU time [us]", "act_cpu_us", ".0f")
    if "act_paper_us" in r:
        row("act (fnn_flc preset paper, an episode of its own) [us]", "act_paper_us", ".0f", "< 40")
        row("- its CPU time [us]", "act_paper_cpu_us", ".0f")
    row("codec obs + cmd, rest of the master [us]", "codec_us", ".0f")
    row("co-simulation step (cosim run) [us]", "cosim_step_us", ".0f")
    row("co-sim rate / in-process rate", "cosim_over_inproc", ".2f")
    row("bus overhead / zenoh round trip", "bus_overhead_ratio", ".2f", "<= 1.5")
    row("start-up to first observation [s]", "startup_s", ".2f", "< 0.8")
    row("episode overhead in a batch [ms]", "episode_overhead_ms", ".0f", "< 50")
    row("batch, 1 co-simulated worker [episodes/s]", "batch_eps_per_s_1", ".2f")
    row("batch speed-up, 2 co-simulated workers (steady state)", "batch_speedup_2", ".2f", ">= 1.7")
    row("- the same by wall time (start-up and tail included)", "batch_wall_speedup_2", ".2f")
    row("batch, 1 in-process worker [episodes/s]", "inproc_batch_eps_per_s", ".2f")
    row("1 in-process worker / 1 co-simulated worker", "inproc_over_cosim_batch", ".2f", ">= 2.5")
    row("batch speed-up, 2 in-process workers (steady state)", "inproc_batch_speedup_2", ".2f", ">= 1.85")
    if "inproc_over_cosim_batch_cpu" in r:
        row("CPU per episode, 1 co-simulated worker, all processes [ms]", "batch_cpu_ms_per_episode", ".0f")
        row("CPU per episode, 1 in-process worker [ms]", "inproc_batch_cpu_ms_per_episode", ".0f")
        row("- co-simulated CPU / in-process CPU", "inproc_over_cosim_batch_cpu", ".2f")
    for name, rate in r.get("env_steps_per_s", {}).items():
        transport, n = name.split(" x")
        lines.append(f"| Gymnasium env steps per second, {transport}, {n} env(s) | {rate:.0f} | |")
    lines += ["", "| scaling | obstacles | rays | in-process step [us] | plant [us] | act [us] | co-sim step [us] "
              "| co-sim rate / in-process | bus overhead / rtt |", "|" + " --- |" * 9]
    for s in r["scaling"]:
        def cell(key: str, fmt: str, s=s) -> str:
            return format(s[key], fmt) if key in s else "-"

        lines.append(f"| {s['axis']} | {s['obstacles']} | {s['rays']} | {cell('inproc_step_us', '.0f')} | "
                     f"{cell('plant_step_us', '.0f')} | {cell('act_us', '.0f')} | {cell('cosim_step_us', '.0f')} | "
                     f"{cell('cosim_over_inproc', '.2f')} | {cell('bus_overhead_ratio', '.2f')} |")
    return "\n".join(lines)
