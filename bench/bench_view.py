"""What the Foxglove view costs: the lock-step's wall time per step with and without ``--live``
(with a subscribed client), and the time to write view.mcap after the episode, per step.

The wall time per step is read from run.mcap (receipt times of the plant's step records, first
to last), so process start-up and the view written after the episode are not in it. Each setting
runs ``--repeat`` times, interleaved; the median is printed.

    python bench/bench_view.py                       # fig4_static, 3 runs per setting
    python bench/bench_view.py --scenario random_dynamic --repeat 5
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from orchestrator.episode.procs import free_loopback_port  # noqa: E402
from orchestrator.record.recorder import read_messages  # noqa: E402


def step_wall_ms(log: Path) -> tuple[float, int]:
    """(wall ms per step, steps) from the receipt times of the step records."""
    times = [t for topic, _p, t in read_messages(log) if topic.endswith("/step")]
    return (times[-1] - times[0]) / 1e6 / (len(times) - 1), len(times) - 1


def subscribe_all(port: int, stop: threading.Event) -> None:
    """A Foxglove WebSocket client subscribed to every channel, reading until the server goes."""
    from websockets.sync.client import connect

    deadline = time.monotonic() + 30
    while True:
        try:
            ws = connect(f"ws://127.0.0.1:{port}", subprotocols=["foxglove.sdk.v1"], open_timeout=5)
            break
        except OSError:
            if time.monotonic() > deadline:
                return
            time.sleep(0.05)
    with ws:
        next_id = 0
        try:
            while not stop.is_set():
                message = ws.recv(timeout=30)
                if isinstance(message, str) and json.loads(message)["op"] == "advertise":
                    subs = []
                    for channel in json.loads(message)["channels"]:
                        subs.append({"id": next_id, "channelId": channel["id"]})
                        next_id += 1
                    ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
        except Exception:  # the server stopped with the run
            return


def one(base: Path, name: str, scenario: str, live: bool) -> tuple[float, int, float]:
    out = base / name
    argv = [sys.executable, "-m", "orchestrator", "run", "--scenario", scenario, "--out", str(out), "--quiet"]
    stop, client = threading.Event(), None
    if live:
        port = free_loopback_port()
        argv += ["--live", "--live-port", str(port)]
        client = threading.Thread(target=subscribe_all, args=(port, stop), daemon=True)
        client.start()
    done = subprocess.run(argv, cwd=REPO, capture_output=True, text=True, timeout=600)
    stop.set()
    if done.returncode != 0:
        raise SystemExit(f"{name}: cosim run exited {done.returncode}: {done.stderr.strip()}")
    ms, steps = step_wall_ms(out / "run.mcap")
    from orchestrator.view.foxglove_log import write_view

    start = time.perf_counter()
    write_view(out / "run.mcap", base / f"{name}.view.mcap")
    return ms, steps, (time.perf_counter() - start) * 1e3 / (steps + 1)


def main(scenario: str, repeat: int) -> None:
    import foxglove  # noqa: F401  (its import, 0.3 s or so, is not the view's cost per step)

    results: dict[str, list[tuple[float, int, float]]] = {"plain": [], "live": []}
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(repeat):
            for setting in results:
                results[setting].append(one(Path(tmp), f"{setting}{i}", scenario, setting == "live"))
    for setting, rows in results.items():
        print(f"{setting:6s} {scenario}: {rows[0][1]} steps, lock-step "
              f"{statistics.median(r[0] for r in rows):.2f} ms/step wall (runs: "
              f"{', '.join(f'{r[0]:.2f}' for r in rows)}), view.mcap written after the episode "
              f"{statistics.median(r[2] for r in rows):.3f} ms/step")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="fig4_static")
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    main(args.scenario, args.repeat)
