#!/usr/bin/env python3
"""Random right-hand targets for `wbc scenario reach` and `tools/mujoco/mujoco_driver.py`,
as docs/continuity.md and docs/contact.md draw them: Python's `random.seed(SEED)`, then
COUNT points x ∈ U(−0.8, 1.0), y ∈ U(−1.0, 0.6), z ∈ U(0, 2) m (with --wide: x, y ∈
U(−1.5, 1.5), z ∈ U(−0.2, 2.5)), rounded to 1 cm.

    target/release/wbc scenario reach $(tools/targets.py 23 40) --out out/s23
    target/release/wbc scenario reach --tour 1.0 $(tools/targets.py 23 40) --out out/t23
    venv/bin/python tools/mujoco/mujoco_driver.py --tour 1.0 $(tools/targets.py 23 40 --goal)
"""
import argparse
import random

ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
ap.add_argument("seed", type=int, help="random.seed of the draw")
ap.add_argument("count", type=int, help="how many targets")
ap.add_argument("--wide", action="store_true", help="the wide box (x, y ±1.5 m, z −0.2 to 2.5 m)")
ap.add_argument("--goal", action="store_true", help="print `--goal X Y Z` (the MuJoCo driver's form)")
a = ap.parse_args()
if a.count < 0:
    ap.error("count must be ≥ 0")
random.seed(a.seed)
box = ((-1.5, 1.5), (-1.5, 1.5), (-0.2, 2.5)) if a.wide else ((-0.8, 1.0), (-1.0, 0.6), (0.0, 2.0))
out = []
for _ in range(a.count):
    x, y, z = (random.uniform(lo, hi) for lo, hi in box)
    out.append(f"--goal {x:.2f} {y:.2f} {z:.2f}" if a.goal else f"--target={x:.2f},{y:.2f},{z:.2f}")
print(" ".join(out))
