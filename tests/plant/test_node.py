"""The plant node's start of an episode on a real zenoh session (its own router, one client)."""

from __future__ import annotations

from bus_runtime.transport import BusOptions, open_session
from bus_schemas import Keys
from plant.node import PlantNode
from tests.helpers import free_port, wait_for


def test_the_plant_asks_its_router_about_a_token_its_inbox_has_not_seen():
    # A reset can reach the plant before the liveliness history of its subscriber does (zenoh delivers
    # it on its own threads): before aborting a start for a missing controller the plant asks the router.
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    with open_session("plant", BusOptions(listen=(endpoint,))) as router, \
            open_session("controller", BusOptions(connect=(endpoint,), no_listen=True), wait_s=10) as client:
        node = PlantNode(router, "asking")
        try:
            assert not node._alive_now("controller") and not node.present["controller"]
            token = client.liveliness().declare_token(Keys("asking").alive("controller"))
            wait_for(lambda: node._alive_now("controller"), 10, "the controller's token at the router")
            assert node.present["controller"]  # known from the answer, whatever the inbox holds
            node.present["controller"] = False  # as if the history were still on its way
            assert node._alive_now("controller") and node.present["controller"]
            token.undeclare()
            wait_for(lambda: not node._alive_now("controller"), 10, "the token gone at the router")
        finally:
            node.close()
