"""Generated worlds for the environment: a family and a difficulty drawn per reset (curricula).

``worlds={"family": ["passage", "crowd"], "difficulty": [0.2, 0.8]}`` (a list of names is drawn from
uniformly, a pair of numbers is a range drawn from uniformly; a single value stays), overridden per
reset by ``reset(options={"family": ..., "difficulty": ...})``. The world is the world generator's
``worlds.generate(family, difficulty, seed)`` (:mod:`worlds`) with the reset's seed, so a reset with
seed s gives the world ``cosim worlds`` writes for that family, difficulty and seed.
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
    from worlds import WorldError, generate

    spec = {**worlds, **{k: v for k, v in options.items() if k in ("family", "difficulty")}}
    unknown = sorted(set(spec) - {"family", "difficulty"})
    if unknown or "family" not in spec:
        raise ValueError("generated worlds take a family and a difficulty (worlds={'family': ..., 'difficulty': ...})")
    try:
        return generate(_pick(spec["family"], rng), _pick(spec.get("difficulty", 0.5), rng), seed).scenario
    except WorldError as err:
        raise ValueError(str(err)) from err
