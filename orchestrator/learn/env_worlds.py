"""Generated worlds for the environment: a family and a difficulty drawn per reset (curricula).

``worlds={"family": ["passage", ...], "difficulty": [0.2, 0.8]}`` (lists are drawn from uniformly, a
pair of numbers as a range) or ``reset(options={"family": ..., "difficulty": ...})``; the world is
``worlds.generate(family, difficulty, seed)`` of the world generator, with the reset's seed.
"""

from __future__ import annotations

from bus_schemas.scenario import Scenario


def _pick(value, rng):
    if isinstance(value, list | tuple):
        if len(value) == 2 and all(isinstance(v, int | float) and not isinstance(v, bool) for v in value):
            return float(rng.uniform(value[0], value[1]))
        return value[int(rng.integers(len(value)))]
    return value


def draw_world(worlds: dict, options: dict, seed: int, rng) -> Scenario:
    try:
        from worlds import generate
    except ImportError as err:
        raise ValueError("generated worlds need the world generator (the worlds package), which is not installed") \
            from err
    spec = {**worlds, **{k: v for k, v in options.items() if k in ("family", "difficulty")}}
    if "family" not in spec:
        raise ValueError("a generated world needs a family (worlds={'family': ...} or reset options)")
    return generate(_pick(spec["family"], rng), _pick(spec.get("difficulty", 0.5), rng), seed)
