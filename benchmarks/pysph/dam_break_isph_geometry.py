"""PySPH 2D dam break in the isph project's geometry, for timing PySPH's
incompressible schemes (``--scheme sisph`` and ``--scheme iisph``).

A thin subclass of ``pysph.examples.dam_break_2d.DamBreak2D`` (PySPH 1.0b2):

* geometry: water column 0.5 m wide x 1.0 m high against the left wall of a
  tank 2.0 m wide and 1.5 m high (4 layers of wall particles, as the example
  uses by default); rho0 = 1000, g = 9.81, nu = 1e-6 (``--nu``, the example's
  own default is 0.0), h = 1.3 dx, m = rho0 dx^2;
* fixes the example's two defects: its particles keep the module-level h and m
  whatever ``--dx`` is (here h and m follow ``--dx``), and under ``--scheme
  sisph`` its dt is lost (falls back to 1e-3 s) -- pass ``--timestep``;
* fluid lattice: nx = int(0.5/dx), ny = int(1.0/dx) particles at x = i dx,
  y = j dx (i, j >= 1); the innermost wall layer lies on x = 0 and y = 0, as in
  the example;
* times ``solver.solve()`` only (the case is generated and compiled in
  ``setup()``, which is timed separately), records every step's dt, and prints
  one ``RESULT {json}`` line at the end with the particle counts, steps, dt
  statistics, wall times, the surge front (max x of the fluid, and the
  front of the connected fluid near the bed, ignoring stray particles) and
  the number of fluid particles faster than 3 m/s.

Needs PySPH 1.0b2 in its own virtual environment (outside the repository)::

    python3 -m venv /work/pysph-venv
    /work/pysph-venv/bin/pip install numpy cython cyarray mako setuptools wheel
    /work/pysph-venv/bin/pip install --no-build-isolation pysph==1.0b2

Run it from this folder with that environment's python, e.g.::

    /work/pysph-venv/bin/python dam_break_isph_geometry.py --scheme sisph \
        --dx 0.00833 --timestep 3.05e-4 --tf 0.1 --disable-output -q \
        -d /tmp/pysph_runs/sisph_60

    /work/pysph-venv/bin/python dam_break_isph_geometry.py --scheme iisph \
        --dx 0.00833 --tf 0.1 --disable-output -q -d /tmp/pysph_runs/iisph_60

For iisph at a fixed step add ``--timestep 3.05e-4 --no-adaptive-timestep``
(its adaptive step diverges at dx = 0.00408; see RESULTS.md).  Add ``--openmp``
(with ``OMP_NUM_THREADS=2 OMP_WAIT_POLICY=PASSIVE``) for
threads.  The first run of a configuration compiles it (cached in ~/.pysph);
``setup_s`` in the RESULT line shows how long setup took.
"""

import json
import os
import sys
import time

import numpy as np
import pysph.examples.dam_break_2d as db
from compyle.config import get_config
from pysph.base.utils import get_particle_array
from pysph.tools.geometry import get_2d_tank

# --- our geometry, set at module level so that the example's scheme set-up
# (c0, pref, vref) is consistent with it -------------------------------------
COLUMN_W, COLUMN_H = 0.5, 1.0
TANK_W, TANK_H = 2.0, 1.5
db.fluid_column_width = COLUMN_W
db.fluid_column_height = COLUMN_H
db.container_width = TANK_W
db.container_height = TANK_H
db.g = 9.81
db.ro = 1000.0
db.vref = np.sqrt(2 * db.g * COLUMN_H)
db.co = 10.0 * db.vref
db.B = db.co * db.co * db.ro / db.gamma
db.hdx = 1.3


class DamBreakISPHGeometry(db.DamBreak2D):

    def add_user_options(self, group):
        super().add_user_options(group)
        group.add_argument(
            '--nu', action='store', type=float, dest='nu', default=1e-6,
            help='Kinematic viscosity (the example uses 0.0).'
        )
        group.add_argument(
            '--front-every', action='store', type=float, dest='front_every', default=0.0,
            help='Record the surge front every this many simulated seconds (0 = only at the end); '
                 'the RESULT line then holds "fronts": [[t, connected front, max x], ...].'
        )

    def consume_user_options(self):
        # set the module-level dx, h, m and nu *before* the scheme and the
        # particles are made, so nothing keeps the example's defaults
        db.dx = self.options.dx
        db.hdx = self.options.hdx
        db.h = db.hdx * db.dx
        db.m = db.ro * db.dx ** 2
        db.nu = self.options.nu
        super().consume_user_options()
        self.co = db.co
        self._dts = []
        self._fronts = []
        self._front_next = 0.0
        # create_scheme() ran in __init__, before the options were parsed, so
        # it saw the module's nu; put the requested nu on every scheme (SISPH
        # and IISPH read self.nu when they build their equations)
        for s in self.scheme.schemes.values():
            if hasattr(s, 'nu'):
                s.nu = self.options.nu

    def create_particles(self):
        dx, h, m, ro = self.dx, self.h, db.ro * self.dx ** 2, db.ro
        nlayers = 4
        xt, yt = get_2d_tank(dx=dx, length=TANK_W, height=TANK_H,
                             base_center=[TANK_W / 2, 0],
                             num_layers=nlayers)
        nx = int(COLUMN_W / dx + 1e-6)
        ny = int(COLUMN_H / dx + 1e-6)
        xf, yf = np.mgrid[1:nx + 1, 1:ny + 1] * dx
        xf, yf = xf.ravel(), yf.ravel()
        fluid = get_particle_array(name='fluid', x=xf, y=yf, h=h, m=m, rho=ro)
        boundary = get_particle_array(name='boundary', x=xt, y=yt, h=h, m=m,
                                      rho=ro)
        self.scheme.setup_properties([fluid, boundary])
        if self.options.scheme == 'iisph':
            # as in the example: nudge off the wall
            fluid.x += dx / 4
        self.kernel_corrections(fluid, boundary)
        self._nx, self._ny = nx, ny
        print("fluid %d (%d x %d), boundary %d, h = %g, m = %g" % (
            fluid.get_number_of_particles(), nx, ny,
            boundary.get_number_of_particles(), h, m))
        return [fluid, boundary]

    def post_step(self, solver):
        self._dts.append(solver.dt)
        every = getattr(self.options, "front_every", 0.0) or 0.0
        if every > 0 and solver.t >= self._front_next - 1e-12:
            pas = {pa.name: pa for pa in self.particles}
            fl = pas['fluid']
            self._fronts.append((float(solver.t), connected_front(fl.x, fl.y, self.dx),
                                 float(np.nanmax(fl.x))))
            self._front_next += every
        if len(self._dts) % 100 == 0:
            # progress line (stderr), so long runs can be watched
            sys.stderr.write("step %d t %.5f dt %.3e wall %.1f s\n" % (
                len(self._dts), solver.t, solver.dt,
                time.time() - self._t_start))
            sys.stderr.flush()


def connected_front(x, y, dx):
    """Surge front ignoring stray particles: the largest x reached by the
    fluid near the bed (y < 0.05 m) before the first gap wider than 3 dx."""
    xs = np.sort(x[np.isfinite(x) & (y < 0.05)])
    if len(xs) == 0:
        return None
    gaps = np.nonzero(np.diff(xs) > 3 * dx)[0]
    return float(xs[gaps[0]] if len(gaps) else xs[-1])


def main():
    app = DamBreakISPHGeometry()
    t0 = time.time()
    app.setup()
    t1 = app._t_start = time.time()
    c1, load1 = time.process_time(), os.getloadavg()[0]
    app.solve()
    t2 = time.time()
    c2, load2 = time.process_time(), os.getloadavg()[0]
    pas = {pa.name: pa for pa in app.particles}
    fl, bd = pas['fluid'], pas['boundary']
    nf, nb = fl.get_number_of_particles(), bd.get_number_of_particles()
    x, y = fl.x, fl.y
    vmag = np.sqrt(fl.u ** 2 + fl.v ** 2)
    dts = np.asarray(app._dts)
    front_conn = connected_front(x, y, app.dx)
    steps = len(dts)
    solve_s = t2 - t1
    res = dict(
        scheme=app.options.scheme, dx=app.dx, h=app.h, nu=app.scheme.scheme.nu,
        n_fluid=nf, n_boundary=nb, n_total=nf + nb,
        nx=app._nx, ny=app._ny,
        openmp=bool(get_config().use_openmp),
        omp_num_threads=os.environ.get('OMP_NUM_THREADS'),
        t_end=float(app.solver.t), steps=steps,
        dt_first=float(dts[0]) if steps else None,
        dt_min=float(dts.min()) if steps else None,
        dt_mean=float(dts.mean()) if steps else None,
        dt_max=float(dts.max()) if steps else None,
        dt_last=float(dts[-1]) if steps else None,
        setup_s=t1 - t0, solve_s=solve_s, solve_cpu_s=c2 - c1,
        loadavg_start=load1, loadavg_end=load2,
        s_per_step=solve_s / max(steps, 1),
        particle_steps_per_s=(nf + nb) * steps / solve_s,
        wall_s_per_sim_s=solve_s / float(app.solver.t),
        front_x=float(np.nanmax(x)), front_x_connected=front_conn,
        max_y=float(np.nanmax(y)),
        vmax=float(np.nanmax(vmag)),
        n_fast=int(np.sum(vmag > 3.0)),
        n_nan=int(np.sum(~np.isfinite(x) | ~np.isfinite(y))),
        n_outside=int(np.sum((x < -0.05) | (x > TANK_W + 0.05) | (y < -0.05))),
        n_dt_lt_1e7=int(np.sum(dts < 1e-7)) if steps else 0,
        fronts=app._fronts,
    )
    print("RESULT " + json.dumps(res))


if __name__ == '__main__':
    main()
