"""`isph accuracy` end to end: outputs, their format, and one-line errors for bad options."""

import json

import pytest

from isph.cli import main


def test_accuracy_command_writes_csv_json_and_figure(tmp_path, capsys):
    out = tmp_path / "acc"
    assert main(["accuracy", "--out", str(out), "--n", "100", "400", "--repeats", "1"]) == 0
    records = json.loads((out / "accuracy.json").read_text())
    assert len(records) == 4 * 2 * 2 * 2  # schemes x layouts x regions x N
    assert {r["layout"] for r in records} == {"uniform", "random"}
    assert {r["region"] for r in records} == {"inner", "boundary"}
    header = (out / "accuracy.csv").read_text().splitlines()[0]
    assert header == "scheme,layout,region,n,dx,h_over_dx,error_x,error_y,seconds"
    assert (out / "accuracy.png").stat().st_size > 10_000
    printed = capsys.readouterr().out
    assert "random nodes, inner area" in printed and "slope" in printed


@pytest.mark.parametrize(
    "argv, fragment",
    [
        (["--n", "500"], "--n: 500 is not a perfect square"),
        (["--h-over-dx", "-1"], "--h-over-dx: must be between"),
        (["--h-over-dx", "abc"], "--h-over-dx: expected a number"),
        (["--schemes", "kgc"], "--schemes: invalid choice: 'kgc'"),
        (["--function", "cubic"], "--function: invalid choice"),
        (["--seed", "-3"], "--seed: must be at least 0"),
    ],
)
def test_bad_option_values_get_one_line_errors_naming_the_option(tmp_path, argv, fragment, isph_cli):
    proc = isph_cli("accuracy", "--out", str(tmp_path), *argv)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and fragment in lines[0], proc.stderr
    assert "Traceback" not in proc.stderr


def test_out_must_not_be_a_file(tmp_path, isph_cli):
    f = tmp_path / "file.txt"
    f.write_text("x")
    proc = isph_cli("accuracy", "--out", str(f))
    assert proc.returncode == 2 and "is not a directory" in proc.stderr


def test_help_documents_every_option(isph_cli):
    proc = isph_cli("accuracy", "--help")
    assert proc.returncode == 0
    for option in ("--out", "--function", "--n", "--h-over-dx", "--schemes", "--kernel", "--seed", "--repeats"):
        assert option in proc.stdout
