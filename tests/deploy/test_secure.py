"""The secure recipe of docs/deploy, really applied: mutual TLS, and the plant's access control that
every message of a run passes through (real zenoh; the recipe's files as shipped, their certificate
directory pointed at certificates this test makes)."""

from __future__ import annotations

import json
import threading
import time

import pytest
import zenoh

from bus_runtime.transport import BusOptions, make_config
from bus_schemas import Command, End, Observation, Reset, StepRecord, encode
from bus_schemas.scenario import load
from orchestrator.record.recorder import read_messages
from tests.deploy.common import CHANNELS, EPISODE_ARGS, RUN_ID, assert_same_episode, make_certs, recipe_config
from tests.helpers import free_port, wait_for

KINDS = ("reset", "world", "task", "ready", "obs", "cmd", "step", "end")
MAY_PUBLISH = {"controller": {"cmd", "ready"}, "orchestrator": {"reset"}}
MAY_RECEIVE_FROM_PLANT = {"controller": {"task", "obs", "end", "reset"}, "orchestrator": set(KINDS)}
MAY_HOLD_TOKEN = {"controller": {"controller"}, "orchestrator": {"orchestrator"}}


def _extra(**keys) -> dict[str, str]:
    return {key.replace("__", "/"): json.dumps(value) for key, value in keys.items()}


def _plant(certs, tmp_path, endpoint: str, extra: dict[str, str] | None = None):
    return make_config("plant", BusOptions(listen=(endpoint,), config_file=str(recipe_config("plant", certs, tmp_path)),
                                           extra=extra or {}))


def _client(role: str, certs, tmp_path, endpoint: str, extra: dict[str, str] | None = None, name: str | None = None):
    path = recipe_config(role, certs, tmp_path, name=name)
    return make_config(role, BusOptions(connect=(endpoint,), config_file=str(path), extra=extra or {}))


def test_a_client_without_a_certificate_of_the_recipes_ca_cannot_connect(certs, tmp_path):
    other = make_certs(tmp_path / "other-ca")  # same roles, another CA
    endpoint = f"tls/127.0.0.1:{free_port()}"
    trust_plant = _extra(transport__link__tls__root_ca_certificate=str(certs / "ca.pem"))
    no_cert = make_config("controller", BusOptions(connect=(endpoint,), extra=trust_plant))
    foreign = _client("controller", other, tmp_path, endpoint, extra=trust_plant, name="foreign")
    with zenoh.open(_plant(certs, tmp_path, endpoint)):
        zenoh.open(_client("controller", certs, tmp_path, endpoint)).close()  # the recipe's own: accepted
        for what, conf in [("no certificate", no_cert), ("a certificate of another CA", foreign)]:
            with pytest.raises(zenoh.ZError):
                zenoh.open(conf).close()
                pytest.fail(f"a client with {what} connected")
    # the control: the same two clients are accepted by a TLS router that does not ask for a client
    # certificate, so what refused them above is mutual TLS
    endpoint = f"tls/127.0.0.1:{free_port()}"
    server_auth_only = _extra(transport__link__tls__enable_mtls=False, access_control__enabled=False)
    no_cert = make_config("controller", BusOptions(connect=(endpoint,), extra=trust_plant))
    foreign = _client("controller", other, tmp_path, endpoint, extra=trust_plant, name="foreign")
    with zenoh.open(_plant(certs, tmp_path, endpoint, server_auth_only)):
        for conf in (no_cert, foreign):
            zenoh.open(conf).close()


class Receiver:
    """What one session received: (run, kind, payload) of its samples and the tokens it saw; on
    cosim/*/** as the orchestrator subscribes, or one key per kind as the plant and the controller do."""

    def __init__(self, session, kinds=None) -> None:
        self.samples: list[tuple[str, str, bytes]] = []
        self.tokens: list[tuple[str, str]] = []
        keys = ["cosim/*/**"] if kinds is None else [f"cosim/*/{k}" for k in kinds]
        self.subs = [session.declare_subscriber(key, self._on_sample) for key in keys]
        self.subs.append(session.liveliness().declare_subscriber("cosim/*/alive/*", self._on_token))

    def _on_sample(self, sample) -> None:
        _, run, kind = str(sample.key_expr).split("/", 2)
        self.samples.append((run, kind, sample.payload.to_bytes()))

    def _on_token(self, sample) -> None:
        if sample.kind == zenoh.SampleKind.PUT:
            _, run, _, role = str(sample.key_expr).split("/")
            self.tokens.append((run, role))

    def kinds(self, run: str) -> set[str]:
        return {kind for r, kind, payload in self.samples if r == run and not payload.startswith(b"barrier")}

    def saw(self, run: str, payload: bytes) -> bool:
        return any(r == run and p == payload for r, _k, p in self.samples)

    def close(self) -> None:
        for sub in self.subs:
            sub.undeclare()


def _through(publisher, run: str, kinds, barrier_kind: str, receivers) -> None:
    """Publish every kind under run, between two barriers (a kind the publisher may send): the
    first shows the path is up, the second that everything sent before it has arrived or never will
    (one session's messages arrive in order)."""
    def opening() -> bool:
        publisher.put(f"cosim/{run}/{barrier_kind}", b"barrier opening")
        return all(r.saw(run, b"barrier opening") for r in receivers)

    wait_for(opening, 10, f"a {barrier_kind} of {run} to get through")
    for kind in kinds:
        publisher.put(f"cosim/{run}/{kind}", f"forged {kind}".encode())
    publisher.put(f"cosim/{run}/{barrier_kind}", b"barrier closing")
    wait_for(lambda: all(r.saw(run, b"barrier closing") for r in receivers), 10, f"the closing {barrier_kind} of {run}")


def _tokens_through(session, run: str, roles, barrier_role: str, receivers) -> list:
    tokens = [session.liveliness().declare_token(f"cosim/{run}/alive/{role}") for role in roles]
    tokens.append(session.liveliness().declare_token(f"cosim/{run}/alive/{barrier_role}"))
    wait_for(lambda: all((run, barrier_role) in r.tokens for r in receivers), 10, f"the {barrier_role} token of {run}")
    return tokens


def _who_gets_what(certs, tmp_path, router_extra: dict[str, str]) -> dict:
    """Each identity publishes every kind and declares every token through the plant's router;
    the plant publishes every kind. Returns what reached the plant and the others."""
    endpoint = f"tls/127.0.0.1:{free_port()}"
    seen: dict = {}
    with zenoh.open(_plant(certs, tmp_path, endpoint, router_extra)) as router:
        plant = Receiver(router, kinds=KINDS)  # as the plant subscribes: one key per kind
        with zenoh.open(_client("orchestrator", certs, tmp_path, endpoint, name="spy")) as spy_session, \
                zenoh.open(_client("controller", certs, tmp_path, endpoint, name="listener")) as listener_session:
            spy, listener = Receiver(spy_session), Receiver(listener_session, kinds=KINDS)
            for identity, barrier_kind in [("controller", "cmd"), ("orchestrator", "reset")]:
                run = f"by-{identity}"
                with zenoh.open(_client(identity, certs, tmp_path, endpoint, name=f"forger-{identity}")) as forger:
                    _through(forger, run, KINDS, barrier_kind, [plant, spy])
                    others = [r for r in ("plant", "controller", "orchestrator") if r != identity]
                    tokens = _tokens_through(forger, run, others, identity, [plant, spy])
                    seen[identity] = {"plant": plant.kinds(run), "orchestrator": spy.kinds(run),
                                      "tokens": {role for r, role in plant.tokens + spy.tokens if r == run}}
                    for token in tokens:
                        token.undeclare()
            _through(router, "by-plant", KINDS, "end", [spy, listener])
            seen["plant"] = {"controller": listener.kinds("by-plant"), "orchestrator": spy.kinds("by-plant")}
            for r in (spy, listener):
                r.close()
        plant.close()
    return seen


def test_each_identity_may_publish_only_its_own_messages(certs, tmp_path):
    seen = _who_gets_what(certs, tmp_path, {})
    for identity, allowed in MAY_PUBLISH.items():
        for receiver in ("plant", "orchestrator"):
            assert seen[identity][receiver] == allowed, (identity, receiver, seen[identity][receiver])
        assert seen[identity]["tokens"] == MAY_HOLD_TOKEN[identity], (identity, seen[identity]["tokens"])
    for receiver, allowed in MAY_RECEIVE_FROM_PLANT.items():
        assert seen["plant"][receiver] == allowed, (receiver, seen["plant"][receiver])
    # the control: the same router without access control lets every forgery through, so what
    # refused them above is the access control in the plant's config, not the clients
    open_bus = _who_gets_what(certs, tmp_path, _extra(access_control__enabled=False))
    for identity in MAY_PUBLISH:
        assert open_bus[identity]["plant"] == set(KINDS) == open_bus[identity]["orchestrator"], open_bus[identity]
        assert open_bus[identity]["tokens"] == {"plant", "controller", "orchestrator"}


class Forger(threading.Thread):
    """A client holding a participant's certificate that keeps publishing what that participant may not."""

    def __init__(self, conf, messages: dict[str, list[bytes]]) -> None:
        super().__init__(daemon=True)
        self.session = zenoh.open(conf)
        self.messages = messages
        self.stop = threading.Event()
        self.sent_ns: list[int] = []

    def run(self) -> None:
        i = 0
        while not self.stop.is_set():
            for kind, payloads in self.messages.items():
                self.session.put(f"cosim/{RUN_ID}/{kind}", payloads[i % len(payloads)])
            self.sent_ns.append(time.time_ns())
            i += 1
            self.stop.wait(0.005)

    def close(self) -> None:
        self.stop.set()
        self.join(timeout=10)
        self.session.close()


def _forgeries() -> dict[str, dict[str, list[bytes]]]:
    """Valid messages that would change the episode if they got through."""
    obs = [encode(Observation(RUN_ID, 0, 10_000 + i, 1000.0, 1.0, 1.0, 0.0, 0.5, 0.0, (1.0,), (0.0,)))
           for i in range(20)]
    step = [encode(StepRecord(RUN_ID, 0, 10_000 + i, 1000.0, 1.0, 1.0, 0.0, 0.5, 0.0, 0.0, 0.0, 0, 1.0, False, (),
                              0.5, 0.0, "track")) for i in range(20)]
    end = [encode(End(RUN_ID, 0, 3, 0.3, "reached", "forged", 0, 0))]
    reset = [encode(Reset(RUN_ID, 0, 0, 99, load("fig4_static"), 2.0))]
    cmd = [encode(Command(RUN_ID, 0, 10_000 + i, 0.5, 1.0, "avoid")) for i in range(20)]
    return {"controller": {"obs": obs, "step": step, "end": end, "reset": reset},
            "orchestrator": {"cmd": cmd, "obs": obs}}


@pytest.mark.slow
def test_an_authorised_episode_over_mutual_tls_gives_the_loopback_results_and_forgeries_never_arrive(
        certs, tmp_path, procs, loopback_ref):
    endpoint = f"tls/127.0.0.1:{free_port()}"
    conf = {role: str(recipe_config(role, certs, tmp_path)) for role in ("plant", "controller", "orchestrator")}
    procs.start("-m", "plant", "--run-id", RUN_ID, "--zenoh-config", conf["plant"], "--listen", endpoint,
                log="plant.log")
    procs.start("-m", "controller", "--run-id", RUN_ID, "--zenoh-config", conf["controller"], "--connect", endpoint,
                log="controller.log")
    forgers = []
    try:
        for identity, messages in _forgeries().items():
            client = _client(identity, certs, tmp_path, endpoint, name=f"forger-{identity}")
            wait_for(lambda c=client: _opens(c), 20, "the plant to accept TLS clients")
            forgers.append(Forger(client, messages))
        for forger in forgers:
            forger.start()
        out = tmp_path / "secure"
        run = procs.start("-m", "orchestrator", "run", "--attach", "--run-id", RUN_ID, "--zenoh-config",
                          conf["orchestrator"], "--connect", endpoint, *EPISODE_ARGS, "--out", str(out), "--quiet",
                          log="run.log")
        assert run.wait(timeout=60) == 0, (tmp_path / "run.log").read_text()
    finally:
        for forger in forgers:
            forger.close()
    assert_same_episode(out, loopback_ref, channels=(*CHANNELS, "ready"))  # rejected_messages included: 0
    assert "rejected" not in (tmp_path / "controller.log").read_text()
    times = [t for topic, _p, t in read_messages(out / "run.mcap") if topic.endswith(("/step", "/end"))]
    for forger in forgers:
        during = [t for t in forger.sent_ns if times[0] <= t <= times[-1]]
        assert len(during) >= 10, f"only {len(during)} forgeries were sent during the episode"


def _opens(conf) -> bool:
    try:
        zenoh.open(conf).close()
    except zenoh.ZError:
        return False
    return True
