"""The paper's dam break in a dozen lines of Python: run it, compare the surge front with Martin & Moyce.

    python examples/dam_break.py [RUN_DIR] [--quick]

--quick runs a coarse version (30 x 60 particles to 0.5 s, a few seconds) - what the test suite does.
"""

import math
import sys

import isph
from isph.analysis.reference import martin_moyce_front

quick = "--quick" in sys.argv
out = next((a for a in sys.argv[1:] if not a.startswith("--")), "runs/example_dam_break")
overrides = ["resolution.dx=0.016666666666666666", "time.t_end=0.5"] if quick else []

case = isph.load_case("dam_break", overrides)
result = isph.run(case, out, overwrite=True)
front = result.probes["front"]                       # metres from the back wall, indexed by t (s)
L, g = 0.5, 9.81
T_table, Z_table = martin_moyce_front()
print(f"{result.summary['steps']} steps in {result.summary['wall_seconds']:.1f} s")
for T, Z in zip(T_table, Z_table):
    t = T / math.sqrt(2 * g / L)
    if t <= front.index[-1]:
        Z_run = float(front.iloc[front.index.get_indexer([t], method="nearest")[0]]) / L
        print(f"T = {T:4.2f}: Z = {Z_run:5.2f} (Martin & Moyce {Z:4.2f})")
