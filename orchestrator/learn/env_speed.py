"""Environment steps per second, per transport and number of environments (for ``cosim bench``).

One environment is stepped directly; several run as a ``gymnasium.vector.AsyncVectorEnv``, one
process (and, on the bus, one plant process) each. The clock runs from the first reset's return
to the last step's, so starting the processes is not counted; episodes that end are reset.
"""

from __future__ import annotations

import time

import numpy as np

ACTION = (0.3, 0.0)  # [m/s, rad/s]: straight on at 60 % of the default robot's top speed


def _make(transport: str, scenario: str):
    def make():
        from orchestrator.learn.env import PathTrackingEnv

        return PathTrackingEnv(scenario, transport=transport)

    return make


def steps_per_second(transport: str = "inprocess", n_envs: int = 1, steps: int = 300,
                     scenario: str = "straight") -> float:
    """Environment steps per second (all environments together) over ``steps`` steps of each."""
    if n_envs == 1:
        env = _make(transport, scenario)()
        try:
            env.reset(seed=0)
            started = time.perf_counter()
            for _ in range(steps):
                _, _, terminated, truncated, _ = env.step(np.array(ACTION, dtype=np.float32))
                if terminated or truncated:
                    env.reset()
            return steps / (time.perf_counter() - started)
        finally:
            env.close()
    from gymnasium.vector import AsyncVectorEnv

    # forkserver: a process that has had a zenoh session cannot fork one that opens another
    envs = AsyncVectorEnv([_make(transport, scenario) for _ in range(n_envs)], context="forkserver")
    try:
        envs.reset(seed=0)
        actions = np.tile(np.array(ACTION, dtype=np.float32), (n_envs, 1))
        started = time.perf_counter()
        for _ in range(steps):
            envs.step(actions)
        return n_envs * steps / (time.perf_counter() - started)
    finally:
        envs.close()


def report(steps: int = 300) -> dict[str, float]:
    """``{"<transport> x<n>": steps per second}`` for both transports with 1 and 2 environments."""
    return {f"{t} x{n}": round(steps_per_second(t, n, steps), 1) for t in ("inprocess", "bus") for n in (1, 2)}


if __name__ == "__main__":
    for name, rate in report().items():
        print(f"{name}: {rate:.0f} env steps/s")
