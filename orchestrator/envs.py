"""Gymnasium environments on the co-simulated plant (:mod:`orchestrator.learn.env`); importing this
registers ``cosim/PathTracking-v0``::

    import gymnasium
    env = gymnasium.make("orchestrator.envs:cosim/PathTracking-v0", scenario="fig4_static")
"""

from __future__ import annotations

from gymnasium.envs.registration import register, registry

ENV_ID = "cosim/PathTracking-v0"

if ENV_ID not in registry:
    register(id=ENV_ID, entry_point="orchestrator.learn.env:PathTrackingEnv", max_episode_steps=None)
