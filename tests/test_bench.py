"""The solver benchmark's bookkeeping: repetitions time the same steps, the fastest is kept, the jobs run
in rounds, and the scaling ratio is read from the scaling case alone. (No timing is asserted.)"""

import pytest

from isph import bench
from isph.setup.cases import load_case


def _record(label, seconds, n=1000):
    return bench.SolverBenchRecord(label, n, n, 10, seconds, n / seconds, 5.0, {"ppe_solve": seconds / 2})


def test_every_repetition_of_a_case_times_the_same_steps():
    case = load_case("dam_break", ["resolution.dx=0.05"])
    first = bench.bench_solver_case(case, 4, warmup=1)
    second = bench.bench_solver_case(case, 4, warmup=1)
    assert (first.n_particles, first.steps) == (second.n_particles, second.steps)
    assert first.ppe_iterations_mean == second.ppe_iterations_mean  # each call starts from the initial state


def test_best_of_rounds_keeps_each_jobs_fastest_repetition_and_runs_the_jobs_in_turn(monkeypatch):
    times = {"a": iter([3.0, 1.0, 2.0]), "b": iter([0.5, 0.7, 0.6])}
    calls = []

    def fake(case, steps, warmup=3, label=None):
        calls.append(label)
        return _record(label, next(times[label]))

    monkeypatch.setattr(bench, "bench_solver_case", fake)
    lines = []
    out = bench.best_of_rounds([("a", None, 10), ("b", None, 10)], 3, lines.append)
    assert calls == ["a", "b", "a", "b", "a", "b"]
    assert [r.case for r in out] == ["a", "b"]
    assert [r.seconds_per_step for r in out] == [1.0, 0.5]
    assert any("round 3 / 3" in line for line in lines)


def test_the_scaling_ratio_is_the_largest_over_the_smallest_cost_of_the_scaling_case():
    records = [_record("dam_break 60x120", 10.0), _record("dam_break ~1e+04", 1.0, 10_000),
               _record("dam_break ~3e+05", 45.0, 300_000), _record("still_tank ~1e+03", 5.0)]
    # cost per particle-step: 100 us at 1e4, 150 us at 3e5; the other cases do not count
    assert bench.scaling_ratio(records) == pytest.approx(1.5)
    assert bench.scaling_ratio(records[:1]) is None
