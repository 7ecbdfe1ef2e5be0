"""The protocol's limits, stated once: what the messages can carry, so what a scenario may ask for."""

from __future__ import annotations

MAX_CONTROL_DT_S = 10.0  # one control period [s] (Task.dt_s, SimSpec.control_dt_s)
MAX_PATH_POINTS = 100_000  # resampled path points (Task.path)
MAX_RAYS = 4096  # range readings per observation (Observation.ranges_m, Task.ray_angles_rad, SensorSpec.rays)
MAX_OBSTACLES = 2_000  # obstacles of a world (World.obstacles, StepRecord.movers); 2,000 build in about 2 s
MAX_SUBSTEPS = 10_000  # physics substeps per control step (sim.control_dt_s * sim.physics_hz)
MAX_TIME_LIMIT_S = 1e6  # of an episode (sim.time_limit_s): about 11.6 days of simulated time
MAX_SEED = 2**63 - 1  # a run's seed (Reset.seed; cosim run --seed, cosim batch --seeds)
MAX_STEP_TIMEOUT_S = 3600.0  # the plant's wait for one command [s] (Reset.step_timeout_s; --step-timeout)
