"""scripts/bench.py's JSON, as issue 7 specifies it (no timing is asserted: speed is the bench's to print).

One run each (SIGMA Case 2 at 10000 and 12000 gridpoints, where ``--repeat`` is the number of runs;
a 400-point reference): the object is keyed by case, then by gridpoint count as a string, with ``ours`` and ``stock`` stage medians, the
two ratios as the stages define them, and per case the fitted exponent and the default's tf error.
"""

import importlib.util
import io
import json
from contextlib import redirect_stdout
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parent.parent / "scripts" / "bench.py"


@pytest.fixture(scope="module")
def result():
    spec = importlib.util.spec_from_file_location("bench", BENCH)
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    out = io.StringIO()
    with redirect_stdout(out):
        args = ["--cases", "sigma_case2", "--gridpoints", "10000", "12000", "--repeat", "1", "--fine", "400"]
        assert bench.main(args + ["--json", "--no-memory", "--large", "0", "--startup", "0"]) == 0
    return json.loads(out.getvalue())


def test_json_is_keyed_by_case_then_gridpoints(result):
    case = result["sigma_case2"]
    for n in ("10000", "12000"):
        entry = case[n]
        stages = {"path", "inverse_kinematics", "constraints", "solve", "checks", "plan", "sampling", "total"}
        assert set(entry["ours"]) == stages
        assert set(entry["stock"]) == {"constraints", "solve", "total"}
        ours, stock = entry["ours"], entry["stock"]
        # one repeat: the medians are that run's, so the ratios are these stages' quotients
        assert entry["ratio_solve"] == pytest.approx((ours["constraints"] + ours["solve"]) / stock["total"])
        assert entry["ratio_total"] == pytest.approx(ours["plan"] / stock["total"])
        checked = ours["constraints"] + ours["solve"] + ours["checks"]
        assert entry["ratio_checked"] == pytest.approx(checked / stock["total"])
        assert ours["checks"] > 0.0
        assert stock["total"] == pytest.approx(stock["constraints"] + stock["solve"])
        compiled = entry["stock_compiled"]  # the same rows through the compiled pass
        assert set(compiled) == {"constraints", "solve", "total"}
        assert compiled["total"] == pytest.approx(compiled["constraints"] + compiled["solve"])
        assert 0.0 < checked < ours["plan"] <= ours["total"]
    assert {"exponent", "exponent_solve", "exponent_tail", "tf_error_default"} <= set(case)


def test_default_error_is_against_the_fine_plan(result):
    case = result["sigma_case2"]
    assert case["gridpoints_converged"] == 400 and case["gridpoints_default"] == 2000
    assert case["tf_error_default"] == pytest.approx(abs(case["tf_default"] - case["tf_converged"]) / case["tf_converged"])
    # the default placement is within 3e-4 of the converged tf (planning/planner.py, DEFAULT_GRIDPOINTS), and
    # Case 2 converges to 3.99147 s (Richardson's extrapolation, tests/test_paper_cases.py)
    assert 3.99147 * (1 - 1e-5) <= case["tf_default"] <= 3.99147 * (1 + 3e-4)


@pytest.mark.slow
def test_third_order_row():
    """--third-order: one run of each plan; its figures are the plans' own (tf, gridpoints, iterations) and
    the quotients of its timings (none asserted)."""
    spec = importlib.util.spec_from_file_location("bench", BENCH)
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    out = io.StringIO()
    with redirect_stdout(out):
        assert bench.main(["--third-order", "1", "--third-order-fine", "0", "--no-warmup", "--json"]) == 0
    row = json.loads(out.getvalue())
    from .test_shipped_results import SHIPPED_TF, TOLERANCE

    name = "panda/polish_sphere_franka.toml"
    assert row["gridpoints"] == 1000  # the third-order default (planning/third_order.py)
    assert row["tf"] == pytest.approx(SHIPPED_TF[name], rel=TOLERANCE[name]) and row["tf_second_order"] < row["tf"]
    assert row["iterations"] > 0  # where the interior point stops is its tolerance's: not compared
    assert row["ratio"] == pytest.approx(row["plan_s"] / row["second_order_plan_s"])
    assert row["per_iteration_ms"] == pytest.approx(1e3 * row["program_s"] / row["iterations"])
    assert "tf_fine" not in row
