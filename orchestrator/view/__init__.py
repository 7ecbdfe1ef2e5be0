"""The episode for Foxglove.

Doors: ``translate`` (``build``, ``ViewBuilder``: the episode as Foxglove messages, pure),
``foxglove_log`` (``write_view``: view.mcap from run.mcap), ``live`` (``LiveView``: ``cosim run
--live``'s WebSocket server), ``panels`` (``layout_json``: docs/foxglove-layout.json); ``command``
(``cosim view``).
"""
