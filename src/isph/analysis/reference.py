"""Measured reference data shipped with the package (src/isph/data, sources in each file's header).

* Martin & Moyce (1952) Table 2: surge front Z = z/L against T = t sqrt(2 g / L).
* Martin & Moyce (1952) Table 6: residual column height over the initial height against
  tau = t sqrt(g / L).

L is the initial column width; the experiment's column was 2L high, like the built-in dam break.

* Zhou, De Kat & Buchner (1999), as plotted in Buchner (2002): the impact pressure p / (rho g H)
  against t sqrt(g / H), H = 0.6 m, at the sensor centred 0.160 m up the downstream wall (two
  independent digitisations of the same curve).
* Converged 2-D *simulations* of the same dam break (not measurements) at four 8.4 mm sensors
  P1-P4 on the downstream wall (centres 6, 30, 60 and 160 mm up): De Courcy et al. (2024),
  incompressible delta-SPH at H/dx = 400, digitised; and TrixiParticles.jl's own H/dx = 400 runs
  (weakly compressible SPH and EDAC). A 2-D model converges to these, not to the tank.
"""

from __future__ import annotations

from importlib import resources

import numpy as np


def read_table(name: str) -> tuple[list[str], np.ndarray]:
    """(column names, data) of a shipped CSV file whose header lines start with '#'."""
    text = resources.files("isph").joinpath("data", name).read_text()
    lines = [ln for ln in text.splitlines() if ln.strip() and not ln.startswith("#")]
    header = lines[0].split(",")
    data = np.array([[float(v) for v in ln.split(",")] for ln in lines[1:]])
    return header, data


def martin_moyce_front() -> tuple[np.ndarray, np.ndarray]:
    """(T, Z): Martin & Moyce Table 2."""
    _, d = read_table("martin_moyce_1952_table_surge_front.csv")
    return d[:, 0], d[:, 1]


def martin_moyce_column() -> tuple[np.ndarray, np.ndarray]:
    """(tau, H / H0): Martin & Moyce Table 6."""
    _, d = read_table("martin_moyce_1952_table_residual_height.csv")
    return d[:, 0], d[:, 1]


#: The two digitisations of the Buchner (2002) sensor curve shipped in src/isph/data.
BUCHNER_DIGITISATIONS = ("trixi", "pysph")


def buchner_pressure(digitisation: str = "trixi", sensor: str = "P1") -> tuple[np.ndarray, np.ndarray]:
    """(t sqrt(g/H), p / (rho g H)) of the Zhou et al. (1999) sensor, as digitised by TrixiParticles
    (sensors P1 and P2) or by PySPH (P1 only). P1 is the sensor centred 0.160 m up the wall."""
    if digitisation == "trixi":
        text = resources.files("isph").joinpath("data", "zhou_1999_buchner_pressure_trixi.csv").read_text()
        rows = [ln.split(",") for ln in text.splitlines() if ln.strip() and not ln.startswith("#")][1:]
        d = np.array([[float(r[2]), float(r[3])] for r in rows if r[0] == sensor])
    elif digitisation == "pysph" and sensor == "P1":
        _, d = read_table("zhou_1999_buchner_pressure_pysph.csv")
    else:
        raise ValueError(f"no {digitisation!r} digitisation of sensor {sensor!r}")
    order = np.argsort(d[:, 0], kind="stable")
    return d[order, 0], d[order, 1]


#: the converged 2-D references of the Zhou dam break: name -> (file, scheme column value or None)
ZHOU_2D_REFERENCES = {"decourcy": ("zhou_1999_2d_reference_decourcy_2024.csv", None),
                      "trixi_wcsph": ("zhou_1999_2d_reference_trixiparticles_h400.csv", "wcsph"),
                      "trixi_edac": ("zhou_1999_2d_reference_trixiparticles_h400.csv", "edac")}
#: the four sensors of the converged references: name -> (bottom, top) on the downstream wall (m)
ZHOU_2D_SENSORS = {"P1": (0.0018, 0.0102), "P2": (0.0258, 0.0342), "P3": (0.0558, 0.0642), "P4": (0.1558, 0.1642)}


def zhou_2d_reference(source: str = "decourcy", sensor: str = "P4") -> tuple[np.ndarray, np.ndarray]:
    """(t sqrt(g/H), p / (rho g H)) of a converged 2-D solution of the Zhou dam break at one of the
    four 8.4 mm sensors P1-P4 (``ZHOU_2D_SENSORS``), sorted in time. ``source``: ``decourcy`` (De
    Courcy et al. 2024, digitised), ``trixi_wcsph`` or ``trixi_edac`` (TrixiParticles.jl, H/dx = 400)."""
    try:
        name, scheme = ZHOU_2D_REFERENCES[source]
    except KeyError:
        raise ValueError(f"unknown 2-D reference {source!r}; expected one of {', '.join(ZHOU_2D_REFERENCES)}") \
            from None
    if sensor not in ZHOU_2D_SENSORS:
        raise ValueError(f"unknown sensor {sensor!r}; expected one of {', '.join(ZHOU_2D_SENSORS)}")
    text = resources.files("isph").joinpath("data", name).read_text()
    rows = [ln.split(",") for ln in text.splitlines() if ln.strip() and not ln.startswith("#")][1:]
    if scheme is None:  # sensor, y_bottom, y_top, t*, p*
        d = np.array([[float(r[3]), float(r[4])] for r in rows if r[0] == sensor])
    else:  # scheme, sensor, t*, p*
        d = np.array([[float(r[2]), float(r[3])] for r in rows if r[0] == scheme and r[1] == sensor])
    order = np.argsort(d[:, 0], kind="stable")
    return d[order, 0], d[order, 1]


def pysph_sisph_front() -> tuple[np.ndarray, np.ndarray]:
    """(t in s, surge front in m from the wall face) of PySPH 1.0b2 ``sisph`` on the built-in dam break's
    geometry (column 0.5 m x 1.0 m, tank 2 m; dx = 0.5/60, fixed dt 3.05e-4 s; the connected front of
    the fluid near the bed): a second 2-D model, run by benchmarks/pysph (the file's header)."""
    _, d = read_table("pysph_sisph_dam_break_front.csv")
    return d[:, 0], d[:, 1]
