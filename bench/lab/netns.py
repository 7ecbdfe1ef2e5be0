"""Two hosts on one machine: two network namespaces joined by a veth pair, with the processes run
in them, added delay, packet loss and a cut link. Used by ``bench/bench_network.py`` and by the
deployment tests (``tests/deploy``).

The plant's host holds the plant (listening on its loopback for the orchestrator, which runs
beside it, and on the veth address for the controller); the controller's host holds the
controller. Nothing is routed beyond the pair: no default route, no address outside it, so traffic
stays inside the two namespaces. Every name carries the creating process's id and a counter, so
parallel runs never collide.
"""

from __future__ import annotations

import itertools
import os
import re
import shutil
import signal
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
PLANT_ADDR = "10.231.0.1"  # /30 on the plant's end of the veth
CONTROLLER_ADDR = "10.231.0.2"
PORT = 7447  # the plant's port on both of its addresses (a fresh namespace has every port free)
RELAY_PORT = 7448  # the delaying relay's, on the plant's veth address
_counter = itertools.count()


class NetnsUnavailable(Exception):
    """Namespaces cannot be made here; the message says why."""


def _run(*argv: str) -> subprocess.CompletedProcess:
    return subprocess.run(argv, capture_output=True, text=True, stdin=subprocess.DEVNULL, timeout=30)


def _check(*argv: str) -> None:
    done = _run(*argv)
    if done.returncode != 0:
        raise RuntimeError(f"{' '.join(argv)}: {done.stderr.strip()}")


def unavailable_reason() -> str | None:
    """Why two namespaces cannot be made here, or None if they can."""
    if os.name != "posix" or os.geteuid() != 0:
        return "network namespaces need root (ip netns add)"
    if shutil.which("ip") is None:
        return "the 'ip' command (iproute2) is not installed"
    return None


class TwoHosts:
    """Two network namespaces, ``plant`` and ``controller``, joined by a veth pair. ``close()``
    (safe twice) ends every process started here, by its id, and deletes both namespaces."""

    def __init__(self, log_dir: Path) -> None:
        tag = f"{os.getpid()}x{next(_counter)}"
        self.ns = {"plant": f"cosimP{tag}", "controller": f"cosimC{tag}"}
        self.dev = {"plant": f"cvP{tag}", "controller": f"cvC{tag}"}  # <= 15 characters
        self.addr = {"plant": PLANT_ADDR, "controller": CONTROLLER_ADDR}
        self.log_dir = log_dir
        self.procs: list[subprocess.Popen] = []
        self.made: list[str] = []
        self.nft_loaded = False

    # -- the network ---------------------------------------------------------------------------

    def create(self) -> TwoHosts:
        reason = unavailable_reason()
        if reason:
            raise NetnsUnavailable(reason)
        for ns in self.ns.values():
            done = _run("ip", "netns", "add", ns)
            if done.returncode != 0:
                raise NetnsUnavailable(f"ip netns add failed: {done.stderr.strip()}")
            self.made.append(ns)
            _check("ip", "-n", ns, "link", "set", "lo", "up")
        p, c = self.dev["plant"], self.dev["controller"]
        _check("ip", "-n", self.ns["plant"], "link", "add", p, "type", "veth", "peer", "name", c,
               "netns", self.ns["controller"])
        for host in ("plant", "controller"):
            _check("ip", "-n", self.ns[host], "addr", "add", f"{self.addr[host]}/30", "dev", self.dev[host])
        self.link(True)
        return self

    def link(self, up: bool) -> None:
        """Bring both ends of the veth up or down (a cut cable)."""
        for host in ("plant", "controller"):
            _check("ip", "-n", self.ns[host], "link", "set", self.dev[host], "up" if up else "down")

    def netem_works(self) -> bool:
        """Whether this kernel has the netem qdisc (tried on the controller's loopback, then removed)."""
        ns = self.ns["controller"]
        if _run("ip", "netns", "exec", ns, "tc", "qdisc", "add", "dev", "lo", "root", "netem", "delay",
                "1ms").returncode != 0:
            return False
        _run("ip", "netns", "exec", ns, "tc", "qdisc", "del", "dev", "lo", "root")
        return True

    def add_delay(self, each_way_ms: float, log: str = "relay.log") -> tuple[str, str]:
        """Delay every packet between the hosts by each_way_ms in each direction. Returns (how,
        endpoint): netem on both veth ends where the kernel has it (the plant's own endpoint), else a
        delaying TCP relay in the plant's namespace (its endpoint, which the controller must use)."""
        if shutil.which("tc") and self.netem_works():
            for host in ("plant", "controller"):
                _check("ip", "netns", "exec", self.ns[host], "tc", "qdisc", "add", "dev", self.dev[host], "root",
                       "netem", "delay", f"{each_way_ms}ms")
            return "netem", f"tcp/{PLANT_ADDR}:{PORT}"
        self.start("plant", str(Path(__file__).with_name("relay.py")), "--listen", f"{PLANT_ADDR}:{RELAY_PORT}",
                   "--to", f"127.0.0.1:{PORT}", "--delay-ms", str(each_way_ms), log=log, module=False)
        return "relay", f"tcp/{PLANT_ADDR}:{RELAY_PORT}"

    def add_loss(self, percent: int) -> str:
        """Drop percent % of the packets in each direction on the controller's end; returns how
        (netem or nftables). Raises NetnsUnavailable when neither is there."""
        if shutil.which("tc") and self.netem_works():
            for host in ("plant", "controller"):
                _check("ip", "netns", "exec", self.ns[host], "tc", "qdisc", "add", "dev", self.dev[host], "root",
                       "netem", "loss", f"{percent}%")
            return "netem"
        if shutil.which("nft") is None:
            raise NetnsUnavailable("neither netem nor nftables ('nft') is available to drop packets")
        dev = self.dev["controller"]
        rules = (
            "table inet cosimloss {\n"
            f"  chain rx {{ type filter hook input priority 0; policy accept; "
            f"iifname \"{dev}\" numgen random mod 100 < {percent} counter drop; }}\n"
            f"  chain tx {{ type filter hook output priority 0; policy accept; "
            f"oifname \"{dev}\" numgen random mod 100 < {percent} counter drop; }}\n"
            "}\n"
        )
        done = subprocess.run(["ip", "netns", "exec", self.ns["controller"], "nft", "-f", "-"], input=rules,
                              capture_output=True, text=True, timeout=30)
        if done.returncode != 0:
            raise NetnsUnavailable(f"nft cannot load a ruleset here: {done.stderr.strip()}")
        self.nft_loaded = True
        return "nftables"

    def dropped_packets(self) -> int | None:
        """Packets the nftables rules dropped so far, both directions (None without them)."""
        if not self.nft_loaded:
            return None
        done = _run("ip", "netns", "exec", self.ns["controller"], "nft", "list", "table", "inet", "cosimloss")
        return sum(int(n) for n in re.findall(r"counter packets (\d+)", done.stdout))

    # -- processes -----------------------------------------------------------------------------

    def start(self, host: str, *argv: str, log: str, module: bool = True) -> subprocess.Popen:
        """Run ``python -m argv...`` (or a script with module=False) in a host's namespace; its output
        goes to log_dir/log. ``ip netns exec`` execs the command, so the process id is python's."""
        head = [sys.executable, "-m"] if module else [sys.executable]
        with open(self.log_dir / log, "ab") as out:
            proc = subprocess.Popen(
                ["ip", "netns", "exec", self.ns[host], *head, *argv], stdout=out, stderr=subprocess.STDOUT,
                stdin=subprocess.DEVNULL, cwd=REPO, start_new_session=True,
                env={**os.environ, "PYTHONUNBUFFERED": "1", "PYTHONPATH": str(REPO)},
            )
        self.procs.append(proc)
        return proc

    def close(self) -> None:
        for proc in self.procs:
            if proc.poll() is None:
                try:
                    os.kill(proc.pid, signal.SIGCONT)
                    proc.kill()
                except ProcessLookupError:
                    pass
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                pass
        self.procs.clear()
        for ns in reversed(self.made):
            _run("ip", "netns", "del", ns)  # deleting a namespace removes the veth end inside it
        self.made.clear()
