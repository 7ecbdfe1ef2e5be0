"""The zenoh configuration: a config file is applied as written, flags override only what they name."""

from __future__ import annotations

import json

import pytest

from bus_runtime.transport import DEFAULT_ENDPOINT, BusOptions, TransportError, endpoints, make_config, open_session
from bus_schemas import Keys
from tests.helpers import free_port, wait_for


def _get(conf, key: str):
    return json.loads(conf.get_json(key))


def _file(tmp_path, text: str) -> str:
    path = tmp_path / "zenoh.json5"
    path.write_text(text)
    return str(path)


def test_defaults_when_nothing_is_named():
    plant = make_config("plant", BusOptions())
    assert _get(plant, "mode") == "router" and _get(plant, "listen/endpoints") == [DEFAULT_ENDPOINT]
    assert _get(plant, "scouting/multicast/enabled") is False and _get(plant, "scouting/gossip/enabled") is False
    client = make_config("controller", BusOptions())
    assert _get(client, "mode") == "client" and _get(client, "connect/endpoints") == [DEFAULT_ENDPOINT]
    assert _get(client, "listen/endpoints") == []
    assert _get(client, "transport/unicast/open_timeout") == 2000  # closing never waits 10 s on a frozen plant
    assert _get(plant, "scouting/delay") == 0  # nothing to scout for: zenoh.open returns at once


def test_the_scouting_delay_is_zenohs_when_a_file_turns_scouting_on_or_names_the_delay(tmp_path):
    gossip = _file(tmp_path, "{ scouting: { gossip: { enabled: true } } }")
    scouting = make_config("plant", BusOptions(config_file=gossip))
    assert _get(scouting, "scouting/delay") is None  # zenoh's own default applies
    named = make_config("plant", BusOptions(config_file=_file(tmp_path, "{ scouting: { delay: 250 } }")))
    assert _get(named, "scouting/delay") == 250


def test_a_config_file_is_applied_as_written_and_flags_override_only_what_they_name(tmp_path):
    conf_file = _file(tmp_path, """{
      listen: { endpoints: ["tcp/127.0.0.1:17001"] },
      connect: { endpoints: ["tcp/127.0.0.1:17002"] },
      scouting: { multicast: { enabled: false } },
      transport: { link: { tx: { lease: 3000 } } },
    }""")
    plant = make_config("plant", BusOptions(config_file=conf_file))
    assert _get(plant, "listen/endpoints") == ["tcp/127.0.0.1:17001"]
    assert _get(plant, "connect/endpoints") == ["tcp/127.0.0.1:17002"]
    assert _get(plant, "transport/link/tx/lease") == 3000
    assert endpoints("plant", BusOptions(config_file=conf_file)) == ("tcp/127.0.0.1:17001",)
    flagged = make_config("plant", BusOptions(listen=("tcp/127.0.0.1:17003",), config_file=conf_file))
    assert _get(flagged, "listen/endpoints") == ["tcp/127.0.0.1:17003"]
    assert _get(flagged, "connect/endpoints") == ["tcp/127.0.0.1:17002"]  # not named by a flag: the file's
    client = make_config("controller", BusOptions(config_file=conf_file, no_listen=True))
    assert _get(client, "connect/endpoints") == ["tcp/127.0.0.1:17002"] and _get(client, "listen/endpoints") == []
    assert endpoints("controller", BusOptions(config_file=conf_file)) == ("tcp/127.0.0.1:17002",)


def test_a_bad_file_is_one_line(tmp_path):
    with pytest.raises(TransportError, match="is invalid"):
        make_config("plant", BusOptions(config_file=_file(tmp_path, "{ mode: ")))
    with pytest.raises(TransportError, match="does not exist"):
        make_config("plant", BusOptions(config_file=str(tmp_path / "none.json5")))


@pytest.mark.slow
def test_a_hand_started_plant_listens_on_the_endpoint_its_file_names(tmp_path, procs):
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    conf_file = _file(tmp_path, json.dumps({"listen": {"endpoints": [endpoint]}}))
    procs.start("-m", "plant", "--run-id", "fromfile", "--zenoh-config", conf_file, log="plant.log")
    seen = []
    with open_session("orchestrator", BusOptions(connect=(endpoint,)), wait_s=20) as session:
        sub = session.liveliness().declare_subscriber(Keys("fromfile").alive("plant"), lambda s: seen.append(s),
                                                      history=True)
        wait_for(lambda: seen, 20, "the plant's liveliness token through the file's endpoint")
        sub.undeclare()


def test_publications_block_rather_than_drop_unless_a_file_says_otherwise(tmp_path):
    assert _get(make_config("plant", BusOptions()), "qos/publication")[0]["config"]["congestion_control"] == "block"
    assert _get(make_config("controller", BusOptions()), "qos/publication")[0]["key_exprs"] == ["cosim/**"]
    own = [{"key_exprs": ["cosim/**"], "config": {"congestion_control": "drop"}}]
    conf_file = _file(tmp_path, json.dumps({"qos": {"publication": own}}))
    assert _get(make_config("plant", BusOptions(config_file=conf_file)), "qos/publication")[0]["config"][
        "congestion_control"] == "drop"


@pytest.mark.slow
def test_cosim_run_spawns_on_the_endpoint_its_config_file_names(tmp_path):
    from tests.helpers import cosim, read_summary

    endpoint = f"tcp/127.0.0.1:{free_port()}"
    conf_file = _file(tmp_path, json.dumps({"listen": {"endpoints": [endpoint]},
                                            "transport": {"link": {"tx": {"lease": 4000}}}}))
    done = cosim("run", "--scenario", "straight", "--zenoh-config", conf_file, "--out", str(tmp_path / "o"), "--quiet")
    assert done.returncode == 0, done.stderr
    assert read_summary(tmp_path / "o")["outcome"] == "reached"
    # the plant was started without --listen and served on the file's endpoint; the controller connected to it
    assert f"plant: serving run {read_summary(tmp_path / 'o')['run_id']} on {endpoint}" in (
        tmp_path / "o" / "plant.log").read_text()
