"""A probe of your own, as a callback on a Simulation: the kinetic energy of the water after every step.

    python examples/custom_probe.py [RUN_DIR] [--quick]

A callback's after_step(sim, report) sees the particle set (sim.particles: positions, velocities,
pressure, ...; fluid first), the time and step (sim.t, sim.n) and the step's report. Read them; do not
change them. on_start(sim) and on_end(sim) bracket the run (the protocol: isph.runtime.callbacks).
"""

import sys

import numpy as np

import isph

quick = "--quick" in sys.argv
out = next((a for a in sys.argv[1:] if not a.startswith("--")), "runs/example_custom_probe")
case = isph.load_case("dam_break", ["resolution.dx=0.025", "time.t_end=0.3" if quick else "time.t_end=1.0"])


class KineticEnergy(isph.Callback):
    def on_start(self, sim):
        self.series = []

    def after_step(self, sim, report):
        n = sim.particles.n_fluid
        u2 = (sim.particles.u[:n] ** 2).sum(axis=1)
        self.series.append((sim.t, 0.5 * float((sim.particles.m[:n] * u2).sum())))


energy = KineticEnergy()
with isph.Simulation(case, out, overwrite=True, callbacks=[energy]) as sim:
    while not sim.done:  # the same run as sim.run() or `isph run` (walls, probes, snapshots, summary)
        report = sim.step()
t, e = np.array(energy.series).T
print(f"{sim.n} steps; kinetic energy {e.max():.1f} J per metre of tank at most, at t = {t[np.argmax(e)]:.3f} s; "
      f"PPE {report.ppe_iterations} iterations in the last step")
