"""The examples in examples/ run (quick versions) and print what they promise; the public API is what
`import isph` gives."""

import json
import runpy
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


@pytest.fixture
def example(capsys, monkeypatch):
    """``example(name, *args)`` runs ``python examples/NAME ARGS`` in this process (as ``__main__``, with
    its own sys.argv) and returns what it printed; an exception in the script fails the test."""

    def run(name, *args):
        monkeypatch.setattr(sys, "argv", [str(EXAMPLES / name), *map(str, args)])
        capsys.readouterr()
        runpy.run_path(str(EXAMPLES / name), run_name="__main__")
        return capsys.readouterr().out

    return run


def test_the_dam_break_example_runs_and_compares_with_martin_moyce(tmp_path, example):
    out = example("dam_break.py", str(tmp_path / "run"), "--quick")
    assert "steps in" in out and "(Martin & Moyce 1.11)" in out
    # the front at T = 0.84 is within 25% of the table (the model runs ahead of the gate-released column)
    line = next(ln for ln in out.splitlines() if ln.startswith("T = 0.84"))
    z = float(line.split("Z =")[1].split("(")[0])
    assert 1.22 <= z <= 1.22 * 1.25
    text = example("read_snapshots.py", str(tmp_path / "run"))
    assert "fluid particles in both" in text and "mean travel" in text


def test_the_custom_probe_example_gets_the_particles_after_every_step(tmp_path, example):
    out = example("custom_probe.py", str(tmp_path / "run"), "--quick")
    steps = int(out.split(" steps;")[0])
    assert steps > 100 and "kinetic energy" in out
    # the loop of sim.step() finished the run as `isph run` does: its summary says so
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["status"] == "completed" and summary["steps"] == steps


def test_the_sweep_example_runs_every_combination(tmp_path, example):
    out = example("sweep.py", str(tmp_path), "--quick")
    rows = [ln for ln in out.splitlines()[1:] if ln.strip()]
    assert len(rows) == 4 and {r.split()[0] for r in rows} == {"c1ki", "sph"}


def test_import_isph_gives_the_api_lazily():
    code = ("import sys, isph; assert 'isph.runtime.simulation' not in sys.modules; "
            "c = isph.load_case('still_tank', ['resolution.dx=0.05', 'time.t_end=0.01']); "
            "print(type(c).__name__, callable(isph.run), isph.CaseError.__name__, "
            "'isph.runtime.simulation' in sys.modules)")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ["Case", "True", "CaseError", "False"]


def test_the_api_runs_a_case_and_returns_its_probes_as_a_dataframe(tmp_path):
    import isph

    result = isph.run(isph.load_case("still_tank", ["resolution.dx=0.05", "time.t_end=0.01"]), tmp_path / "r")
    frame = result.probes
    assert frame.index.name == "t" and list(frame.columns) == ["P_bed", "G_mid"]
    assert result.probe_units["P_bed"] == "Pa" and result.summary["status"] == "completed"
    assert isph.open_run(tmp_path / "r").summary == result.summary
    with pytest.raises(isph.RunDirectoryError):
        isph.run("still_tank", tmp_path / "r")
