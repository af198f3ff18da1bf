"""Write the task files of the two worked examples (run from the repository root):

    python examples/make_tasks.py

- ``hexagon.json``: a hexagonal peg (a 1 × 3 bar whose end is cut to a flat tip 0.4 wide)
  in the rectangular hole of the thesis (clearance 0.1, 45° chamfer of half-width 2.5);
- ``pentagon.json``: an asymmetric pentagonal peg whose end is two unequal faces, in a
  rectangular hole with an asymmetric chamfer (to x = −2.5 on the left, to x = 2.0 and
  half a width lower on the right) and bounds on the tip's x that stay inside its
  mouth, (−1.87, 1.6).

Both are :func:`admlib.geometry.custom_task` parts (docs/theory.md §2); their records are
``python -m admlib optimize --task examples/<name>.json --out examples/<name>.record.json``.
"""
from __future__ import annotations

import math
import sys
from pathlib import Path

from admlib.geometry import Bounds, custom_task
from admlib.records import check_task, dumps

HERE = Path(__file__).resolve().parent


def fixed_part(hole, left_rim, right_rim, depth):
    """The solid around a hole: ``hole`` runs clockwise from the left mouth corner to
    the right one; the chamfers rise from the mouth corners to the rims (x, h)."""
    (bl, h), (br, hr) = left_rim, right_rim
    return [(bl - 1, -depth - 1), (bl - 1, h), (bl, h), *hole, (br, hr), (br + 1, hr),
            (br + 1, -depth - 1)]


def hexagon():
    peg = [(0.5, 0.0), (-0.5, 0.0), (-0.5, -2.5), (-0.2, -3.0), (0.2, -3.0), (0.5, -2.5)]
    hole = [(-0.55, 0.0), (-0.55, -3.0), (0.55, -3.0), (0.55, 0.0)]
    return custom_task(peg, fixed_part(hole, (-2.5, 1.95), (2.5, 1.95), 3.0), mu=0.3,
                       name="hexagon")


def pentagon():
    # V3-V4 and V4-V5 are the two faces of the end, of unequal length and slope, so the
    # tip V4 sits 0.1 right of the axis; the chamfer is 45° on both sides but narrower
    # and lower on the right (rim at x = 2.0, height 1.45) than on the left (2.5, 1.95).
    peg = [(0.5, 0.0), (-0.5, 0.0), (-0.5, -2.4), (0.1, -3.0), (0.5, -2.6)]
    hole = [(-0.55, 0.0), (-0.55, -3.0), (0.55, -3.0), (0.55, 0.0)]
    fixed = fixed_part(hole, (-2.5, 1.95), (2.0, 1.45), 3.0)
    return custom_task(peg, fixed, mu=0.3, name="pentagon",
                       bounds=Bounds(x_tip=(-1.87, 1.6), y_tip=24.5, theta=math.pi / 36))


def main(argv=None) -> int:
    for name, build in (("hexagon", hexagon), ("pentagon", pentagon)):
        path = HERE / f"{name}.json"
        path.write_text(dumps(check_task(build().to_json())))
        print(path, file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
