"""Obstacle-free offset starts: four scenario files for ``cosim batch`` (the FNN-against-untrained check).

Not a test. Writes ``offset_h045.toml`` ... ``offset_h315.toml`` into the given folder: the straight
10 m path, no obstacles, the robot 1.5 m right of the path (y = -1.5) heading 45, 135, 225 or 315 deg
(one heading in each quadrant), then prints the ``cosim batch`` arguments naming them:

    python bench/offset_scenarios.py runs/offsets
    cosim batch $(python bench/offset_scenarios.py runs/offsets) --controller fnn_flc --controller flc --seeds 100-149
"""

from __future__ import annotations

import sys
from pathlib import Path

TEMPLATE = '''description = "Offset start: straight 10 m path, no obstacles, robot 1.5 m right of it heading {h} deg"

[path]
vertices = [[0.0, 0.0], [10.0, 0.0]]
spacing_m = 0.25

[robot]
start = [0.0, -1.5]
start_heading_deg = {h}.0

[sensor]
noise_std_m = 0.01

[arena]
bounds = [-3.0, -4.0, 12.0, 4.0]

[sim]
time_limit_s = 60.0
'''
HEADINGS_DEG = (45, 135, 225, 315)


def main(argv: list[str]) -> int:
    out = Path(argv[0] if argv else "runs/offsets")
    out.mkdir(parents=True, exist_ok=True)
    args = []
    for h in HEADINGS_DEG:
        path = out / f"offset_h{h:03d}.toml"
        path.write_text(TEMPLATE.format(h=h))
        args += ["--scenario", str(path)]
    print(" ".join(args))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
