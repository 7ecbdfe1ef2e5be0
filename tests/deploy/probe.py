"""A bus watcher for the two-host tests: a zenoh client that prints one line per message of a run's
kinds it receives (``KIND episode k``), so a test can wait for a message to reach a host.

    python tests/deploy/probe.py --run-id RUN --connect tcp/10.231.0.1:7447 --kind end
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from bus_runtime.transport import BusOptions, open_session  # noqa: E402
from bus_schemas import SchemaError, decode  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--run-id", required=True)
    parser.add_argument("--connect", required=True)
    parser.add_argument("--kind", action="append", required=True)
    parser.add_argument("--zenoh-config", default=None)
    args = parser.parse_args(argv)
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())

    def on_sample(sample) -> None:
        try:
            msg = decode(sample.payload.to_bytes())
        except SchemaError:
            return
        print(f"{msg.TYPE} {msg.episode} {msg.k}", flush=True)

    with open_session("controller", BusOptions(connect=(args.connect,), config_file=args.zenoh_config),
                      wait_s=30) as session:
        subs = [session.declare_subscriber(f"cosim/{args.run_id}/{kind}", on_sample) for kind in args.kind]
        print("probe: listening", flush=True)
        try:
            stop.wait()
        except KeyboardInterrupt:
            pass
        for sub in subs:
            sub.undeclare()
    return 0


if __name__ == "__main__":
    sys.exit(main())
