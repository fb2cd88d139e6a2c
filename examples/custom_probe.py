"""A probe of your own, as a callback: the kinetic energy of the water after every step.

    python examples/custom_probe.py [RUN_DIR] [--quick]

The callback receives the run loop's state (time, step), the particle set (positions, velocities,
pressure, ...; fluid first) and the step's report. Read them; do not change them.
"""

import sys

import numpy as np

import isph

quick = "--quick" in sys.argv
out = next((a for a in sys.argv[1:] if not a.startswith("--")), "runs/example_custom_probe")
case = isph.load_case("dam_break", ["resolution.dx=0.025", "time.t_end=0.3" if quick else "time.t_end=1.0"])

energy = []


def kinetic_energy(state, particles, report):
    n = particles.n_fluid
    u2 = (particles.u[:n] ** 2).sum(axis=1)
    energy.append((state.t, 0.5 * float((particles.m[:n] * u2).sum())))


isph.run(case, out, overwrite=True, callback=kinetic_energy)
t, e = np.array(energy).T
print(f"{len(t)} steps; kinetic energy {e.max():.1f} J per metre of tank at most, at t = {t[np.argmax(e)]:.3f} s")
