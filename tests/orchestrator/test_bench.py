"""cosim bench: its scenarios, its parts, and (slow) the whole --tiny run with its JSON keys.

No timing is asserted: the numbers only have to be there, positive and finite."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import pytest

from bus_schemas.scenario import load
from orchestrator.bench import bus_runs, inproc, reference, round_trips, suite

KEYS = ("zenoh_rtt_us", "zenoh_rtt_p99_us", "tcp_rtt_us", "inproc_step_us", "plant_step_us", "act_us", "codec_us",
        "ray_batch_us", "cosim_step_us", "cosim_over_inproc", "bus_overhead_ratio", "startup_s",
        "episode_overhead_ms", "batch_speedup_2", "inproc_batch_eps_per_s", "inproc_batch_speedup_2",
        "inproc_over_cosim_batch", "inproc_over_cosim_batch_cpu", "act_cpu_us", "act_paper_us", "act_paper_cpu_us")
SPREAD = ("cosim_over_inproc", "bus_overhead_ratio", "batch_speedup_2", "inproc_batch_speedup_2",
          "inproc_over_cosim_batch")  # ratios from interleaved blocks: with their min and max
PARTS = ("plant_step_us", "act_us", "act_cpu_us", "codec_us", "ray_batch_us", "rays_us", "physics_us", "movers_us",
         "clearance_us", "referee_us", "inproc_step_us")


def test_reference_scenario_has_30_obstacles_5_moving_and_32_rays():
    sc = reference.scenario()
    assert sc.name == "bench"
    assert (sc.random_static.count + sc.random_moving.count, sc.random_moving.count, sc.sensor.rays) == (30, 5, 32)
    assert sc.sim.control_dt_s == load("straight").sim.control_dt_s  # the default control period


@pytest.mark.parametrize("obstacles", reference.OBSTACLE_COUNTS)
def test_obstacle_points_have_a_sixth_moving(obstacles):
    sc = reference.scenario(obstacles=obstacles)
    assert sc.random_static.count + sc.random_moving.count == obstacles
    assert sc.random_moving.count == obstacles // 6


def test_scenario_toml_reads_back_equal(tmp_path):
    sc = reference.scenario(obstacles=96, rays=128)
    path = tmp_path / "s.toml"
    path.write_text(reference.scenario_toml(sc))
    assert load(str(path)) == sc


@pytest.mark.parametrize("kwargs", [{}, {"obstacles": 96}, {"rays": 512}])
def test_inproc_parts_are_positive_and_finite(kwargs):
    out = inproc.inproc(reference.scenario(**kwargs), steps=12)
    for key in PARTS:
        assert math.isfinite(out[key]) and out[key] > 0.0, key
    assert out["ray_batch_us"] <= out["rays_us"]  # the batch alone is part of the sensor's read


def test_payloads_are_an_observation_and_a_command_of_the_scenario():
    from bus_schemas import Command, Observation, decode

    obs, cmd = round_trips.payloads(reference.scenario())
    assert len(decode(obs, expect=Observation).ranges_m) == 32
    assert decode(cmd, expect=Command).behaviour == "track"


def test_round_trips_are_measured_against_a_child():
    obs, cmd = round_trips.payloads(reference.scenario())
    for times in (round_trips.zenoh_rtt(20, obs, cmd), round_trips.tcp_rtt(20, obs, cmd)):
        assert len(times) == 20 and all(t > 0.0 for t in times)


@pytest.mark.slow
def test_tiny_bench_writes_every_key(tmp_path):
    out = tmp_path / "bench.json"
    done = subprocess.run([sys.executable, "-m", "orchestrator", "bench", "--tiny", "--json", str(out)],
                          capture_output=True, text=True, timeout=280, stdin=subprocess.DEVNULL)
    assert done.returncode == 0, done.stderr[-2000:]
    result = json.loads(out.read_text())
    assert result["scenario"] == "bench"
    for key in KEYS:
        assert isinstance(result[key], float) and math.isfinite(result[key]), key
        assert result[key] > 0.0 or key == "bus_overhead_ratio", key  # a difference: noise can make it <= 0
    for key in SPREAD:
        assert result[f"{key}_min"] <= result[key] <= result[f"{key}_max"], key
    axes = {(row["axis"], row["n"]) for row in result["scaling"]}
    assert axes == {("obstacles", n) for n in reference.OBSTACLE_COUNTS} | {("rays", n) for n in reference.RAY_COUNTS}
    assert "| bus overhead / zenoh round trip |" in done.stdout
    assert "| 1 in-process worker / 1 co-simulated worker |" in done.stdout
    rates = result["env_steps_per_s"]  # the Gymnasium environment, both transports, 1 and 2 environments
    assert set(rates) == {"inprocess x1", "inprocess x2", "bus x1", "bus x2"} and min(rates.values()) > 0
    assert "| Gymnasium env steps per second, bus, 2 env(s) |" in done.stdout


@pytest.mark.parametrize("where", ["missing/x.json", "."])
def test_an_unusable_json_path_is_one_line_before_anything_is_measured(tmp_path, monkeypatch, capsys, where):
    from orchestrator.cli import main

    def measured(*args, **kwargs):
        raise AssertionError("measured before the --json path was checked")

    monkeypatch.setattr(suite, "run_bench", measured)
    assert main(["bench", "--tiny", "--json", str(tmp_path / where)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("cosim bench: --json ") and err.count("\n") == 1 and "Traceback" not in err


def test_spread_is_the_median_and_the_extremes_over_the_blocks():
    from orchestrator.bench.interleave import spread

    got = spread([{"a": 3.0, "b": 1.0}, {"a": 1.0}, {"a": 2.0, "b": 5.0}])
    assert got == {"a": 2.0, "a_min": 1.0, "a_max": 3.0, "b": 3.0, "b_min": 1.0, "b_max": 5.0}
    assert spread([{"a": 1.0}, {"a": 2.0}], suffixes=False) == {"a": 1.5}


def test_steady_rate_counts_only_the_window_where_every_worker_runs():
    s = 1_000_000_000
    # worker a: steps at 0..10 s every second; worker b starts at 2 s and ends at 8 s, every half second
    a = ("a", [i * s for i in range(11)])
    b1 = ("b", [2 * s + i * s // 2 for i in range(7)])  # 2.0 .. 5.0 s
    b2 = ("b", [6 * s + i * s // 2 for i in range(5)])  # 6.0 .. 8.0 s (a gap between b's episodes)
    # window 2 s .. 8 s: a's 7 observations, b's 12, over 6 s
    assert bus_runs.steady_rate([a, b1, b2]) == pytest.approx((7 + 12 - 1) / 6.0)
    assert bus_runs.steady_rate([a]) == pytest.approx(10 / 10.0)  # one worker: first to last observation
    assert math.isnan(bus_runs.steady_rate([]))
