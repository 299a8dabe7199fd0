#!/usr/bin/env python3
"""Benchmark: stage timings of toppra-contact beside stock toppra, on the same joint path and grid.

    python scripts/bench.py [--cases sigma_case2 ur5_wipe] [--gridpoints 100 1000 10000]
                            [--repeat 9] [--fine 20000] [--large 50000] [--startup 5]
                            [--json] [--no-memory]
    python scripts/bench.py --cam-rows 2000 200000 [--repeat 3] [--json]
    python scripts/bench.py --third-order 3 [--third-order-fine 3000] [--json]

For each case and gridpoint count, ``--repeat`` fresh plans from the task file
(after one warm-up run), each timed by stage (medians printed); below
:data:`FULL_RUN_POINTS` gridpoints more, as the square root of how much fewer
(``--repeat`` x 3 at 1000, x 10 at 100): short runs are at the mercy of anything
else the machine does. Ours and stock toppra take turns going first.

- ``path``: reading the task, loading the robot, the Cartesian path and the tool
  orientation;
- ``inverse_kinematics``: every new sample of Q(s) (the continuation nodes, the
  gridpoints on both sides of breakpoints, anything else the planner asks);
- ``constraints``: the constraint coefficients on the grid, without their IK
  (toppra's instance set-up);
- ``solve``: TOPP-RA's passes (controllable sets, forward pass);
- ``checks``: the planner's own checks around each solve, which stock toppra does
  not make: the rest margin before (can the tool be held, leave and reach rest?)
  and the solution against every row after;
- ``plan``: all of it, task file to plan; ``sampling``: the dense output
  (``plan.sample()``, 3 exact samples inside each interval); ``total``: both.

Each timed run starts after a garbage collection, with the collector off (as
``timeit`` does). Stock toppra, in the same run, on the same joint path samples at the same
gridpoints (one instance per sub-problem of the plan): toppra's
``JointTorqueConstraint`` with ``pinocchio.rnea`` and, when the task has
velocity limits, ``JointVelocityConstraint``, the same interpolation scheme and
seidel solver; the path is an object that returns the precomputed samples at the
gridpoints, so stock toppra pays nothing for path evaluation. ``constraints`` is
its instance set-up, ``solve`` its passes, ``total`` both.

``stock_compiled``: stock toppra's very constraints and samples through the compiled pass
(:class:`~toppra_contact.planning.passes.CompiledTOPPRA`: the rows assembled as toppra's seidel
wrapper does, then the compiled passes), the pass's speed-up on identical rows. Ours runs the
compiled pass throughout: the kernels are loaded once before any timing, as a batch worker does
(a single plan in a fresh process runs toppra's pass, see ``startup``).

``large``: one plan of the UR5 wipe on ``--large`` gridpoints (50000, the most a task accepts)
and stock toppra on its samples, with the plan's peak memory. ``startup``: medians over
``--startup`` fresh interpreters of what a process pays before its first plan (importing
Pinocchio and toppra, each alone and both, numba, loading the compiled kernels from numba's
cache) and of a first UR5 plan with the default placement, by toppra's pass (the default) and
compiled (numba's load included); ``compile_kernels`` is one compile into an empty cache.

``ratio_solve`` = (ours constraints + solve) / (stock total), what issue 7 asks;
``ratio_checked`` the same with our checks added; ``ratio_total`` = (ours plan) /
(stock total); medians over the runs of each run's ratio.
``exponent`` is the least-squares slope of log(plan time) against
log(gridpoints), ``exponent_solve`` that of constraints + solve, ``exponent_tail``
the slope of the plan time between the two largest counts.
``tf_error_default`` is |tf - tf_fine| / tf_fine for the task as shipped
(its own [solver] gridpoints, or the default) against a plan with ``--fine``
gridpoints. Peak memory: tracemalloc's peak of Python and NumPy allocations in
one extra (untimed) run of each, and the process's peak resident set.
``--third-order N``: instead, the third-order plan of the shipped Franka task
(:data:`THIRD_ORDER`, its default grid) and its second-order plan (the same task without
its jerk and torque-rate limits, its default grid), N runs each taking turns: medians of the
whole plan, the program's own time, the solver's iterations and the time per iteration, and tf
at the default grid against ``--third-order-fine`` gridpoints.
BLAS runs on one thread (``OPENBLAS_NUM_THREADS`` etc. default to 1 here): the
matrices are small, and threads on a shared machine only add waiting and noise.
"""

from __future__ import annotations

import os

# Both sides multiply small matrices (toppra's solver set-up, our checks): with BLAS threads on a
# shared machine those calls wait on each other and their time varies tenfold between runs. One
# thread for both, unless the caller sets otherwise; set before numpy is imported.
for _variable in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_variable, "1")

import argparse
import dataclasses
import gc
import json
import logging
import platform
import resource
import statistics
import sys
import time
import tracemalloc
from importlib import metadata
from pathlib import Path

import numpy as np
import pinocchio as pin
import toppra
from toppra.constraint import DiscretizationType, JointTorqueConstraint, JointVelocityConstraint
from toppra.interpolator import AbstractGeometricPath

from toppra_contact import load_task, plan_contour
from toppra_contact.constraints.limits import joint_limits
from toppra_contact.planning import passes
from toppra_contact.planning.trajectory import ContourPlan

ROOT = Path(__file__).resolve().parent.parent
CASES = {
    "sigma_case2": ROOT / "robots" / "sigma" / "case2.toml",
    "ur5_wipe": ROOT / "docs" / "examples" / "ur5_wipe_table_urdf.toml",  # the URDF's limits, as measured in docs/
}
#: From this many gridpoints on, ``--repeat`` runs; below, repeat * round(sqrt(FULL_RUN_POINTS / gridpoints)).
FULL_RUN_POINTS = 10000
STAGES = ("path", "inverse_kinematics", "constraints", "solve", "checks", "plan", "sampling", "total")
STOCK_STAGES = ("constraints", "solve", "total")
#: The large plan of issue 24: the UR5 wipe on this many gridpoints, one run, its time and peak memory.
LARGE = ("ur5_wipe", 50000)
#: The third-order row of issue 22: the shipped Franka task (jerk and torque-rate limits, a preset).
THIRD_ORDER = ROOT / "robots" / "panda" / "polish_sphere_franka.toml"


class SampledPath(AbstractGeometricPath):
    """Q, B = Q', Bbar = Q'' precomputed at the gridpoints; asking elsewhere is a bug."""

    def __init__(self, gridpoints: np.ndarray, q: np.ndarray, B: np.ndarray, Bbar: np.ndarray) -> None:
        self.gridpoints = gridpoints
        self.samples = (q, B, Bbar)

    @property
    def dof(self) -> int:
        return self.samples[0].shape[1]

    @property
    def path_interval(self) -> np.ndarray:
        return np.array([self.gridpoints[0], self.gridpoints[-1]])

    def __call__(self, path_positions, order: int = 0) -> np.ndarray:
        if not np.array_equal(path_positions, self.gridpoints):
            raise ValueError("the sampled path is only known at its gridpoints")
        return self.samples[order]


def stock_inputs(plan: ContourPlan, task) -> list[tuple[SampledPath, list]]:
    """Stock toppra's paths and constraints, one per sub-problem (not timed: the samples are cached)."""
    robot = plan.joint_path.robot
    model, data = robot.model, robot.data
    limits = joint_limits(robot, task.torque_limit, task.velocity_limit, task.acceleration_limit)
    out = []
    for sub in plan.subproblems:
        grid = sub.gridpoints
        # toppra's JointPath convention: right-hand limits, the left one at the last gridpoint
        right, last = plan.joint_path.evaluate(grid[:-1], "right"), plan.joint_path.evaluate(grid[-1:], "left")
        both = zip((right.q, right.B, right.Bbar), (last.q, last.B, last.Bbar))
        path = SampledPath(grid, *(np.vstack([x, y]) for x, y in both))
        constraints = [
            JointTorqueConstraint(
                lambda q, v, a: pin.rnea(model, data, q, v, a),
                plan.torque_limit,
                np.zeros(robot.nq),
                discretization_scheme=DiscretizationType.Interpolation,
            )
        ]
        if limits.velocity is not None:
            constraints.append(JointVelocityConstraint(np.stack([-limits.velocity, limits.velocity], axis=1)))
        out.append((path, constraints))
    return out


def run_stock(inputs: list[tuple[SampledPath, list]], compiled: bool = False) -> dict[str, float]:
    """Stock toppra on each sub-problem: instance set-up (constraint evaluation), then its passes.

    With ``compiled``, the same constraints through :class:`~toppra_contact.planning.passes.CompiledTOPPRA`:
    the rows assembled as toppra's seidel wrapper assembles them, then the compiled passes.
    """
    times = dict.fromkeys(("constraints", "solve"), 0.0)
    for path, constraints in inputs:
        start = time.perf_counter()
        if compiled:
            instance = passes.CompiledTOPPRA(constraints, path, path.gridpoints)
        else:
            instance = toppra.algorithm.TOPPRA(constraints, path, gridpoints=path.gridpoints, solver_wrapper="seidel")
        built = time.perf_counter()
        sd = instance.compute_parameterization(0.0, 0.0)[1]
        times["solve"] += time.perf_counter() - built
        times["constraints"] += built - start
        if sd is None:
            raise RuntimeError("stock toppra failed on a sub-problem")
    times["total"] = times["constraints"] + times["solve"]
    return times


def run_ours(task_file: Path, gridpoints: int) -> tuple[dict[str, float], ContourPlan, object]:
    """One plan from the task file, timed by stage."""
    start = time.perf_counter()
    task = load_task(task_file)
    read = time.perf_counter() - start
    plan = plan_contour(task, gridpoints)
    planned = time.perf_counter()
    plan.sample()
    done = time.perf_counter()
    t = plan.timings
    times = {
        "path": read + t["path"],
        "inverse_kinematics": t["inverse_kinematics"],
        "constraints": t["constraints"],
        "solve": t["solve"],
        "checks": t["checks"],
        "plan": planned - start,
        "sampling": done - planned,
        "total": done - start,
    }
    return times, plan, task


def untimed_gc(call, *args):
    """``call(*args)`` with Python's garbage collector off, after a collection (as timeit does).

    Our plan allocates many small objects before its solve; a collection that
    happens to fall inside a timed stage would charge that stage for it.
    """
    gc.collect()
    gc.disable()
    try:
        return call(*args)
    finally:
        gc.enable()


def peak_mb(call) -> float:
    """tracemalloc's peak (MB) of what ``call`` allocates."""
    gc.collect()
    tracemalloc.start()
    try:
        call()
        return tracemalloc.get_traced_memory()[1] / 1e6
    finally:
        tracemalloc.stop()


def median_of(runs: list[dict[str, float]], keys) -> dict[str, float]:
    return {k: statistics.median(r[k] for r in runs) for k in keys}


def bench_case(name: str, task_file: Path, counts: list[int], repeat: int, fine: int, memory: bool, log) -> dict:
    result: dict = {}
    run_ours(task_file, counts[0])  # warm-up: imports, file caches, first calls
    for n in counts:
        ours_runs, stock_runs, compiled_runs, ratios = [], [], [], []
        runs = repeat * max(1, round((FULL_RUN_POINTS / n) ** 0.5))
        for k in range(runs):
            # in turns, so that a drift of the machine's speed within a pair favours neither side;
            # stock toppra's inputs are built anew (untimed) for each of its runs
            if k % 2 == 0:
                ours, plan, task = untimed_gc(run_ours, task_file, n)
                stock = untimed_gc(run_stock, stock_inputs(plan, task))
            else:
                stock = untimed_gc(run_stock, stock_inputs(plan, task))
                ours, plan, task = untimed_gc(run_ours, task_file, n)
            ours_runs.append(ours)
            stock_runs.append(stock)
            compiled_runs.append(untimed_gc(run_stock, stock_inputs(plan, task), True))
            ratios.append(
                (
                    (ours["constraints"] + ours["solve"]) / stock["total"],
                    ours["plan"] / stock["total"],
                    (ours["constraints"] + ours["solve"] + ours["checks"]) / stock["total"],
                )
            )
        entry = {
            "ours": median_of(ours_runs, STAGES),
            "stock": median_of(stock_runs, STOCK_STAGES),
            "stock_compiled": median_of(compiled_runs, STOCK_STAGES),
            "ratio_solve": statistics.median(r[0] for r in ratios),
            "ratio_total": statistics.median(r[1] for r in ratios),
            "ratio_checked": statistics.median(r[2] for r in ratios),
            "tf": plan.tf,
            "runs": runs,
        }
        if memory:
            inputs = stock_inputs(plan, task)
            entry["peak_mb"] = {
                "ours": peak_mb(lambda: run_ours(task_file, n)),
                "stock": peak_mb(lambda: run_stock(inputs)),
            }
        result[str(n)] = entry
        log(f"  {name} {n}: done")
    logn = np.log(counts)
    if len(counts) > 1:
        result["exponent"] = float(np.polyfit(logn, np.log([result[str(n)]["ours"]["plan"] for n in counts]), 1)[0])
        solve = [result[str(n)]["ours"]["constraints"] + result[str(n)]["ours"]["solve"] for n in counts]
        result["exponent_solve"] = float(np.polyfit(logn, np.log(solve), 1)[0])
        # between the two largest counts, where fixed costs weigh least
        plan = [result[str(n)]["ours"]["plan"] for n in counts[-2:]]
        result["exponent_tail"] = float(np.log(plan[1] / plan[0]) / np.log(counts[-1] / counts[-2]))
    default = plan_contour(load_task(task_file))
    converged = plan_contour(load_task(task_file), fine)
    result["tf_default"] = default.tf
    result["gridpoints_default"] = int(default.gridpoints.size)
    result["tf_converged"] = converged.tf
    result["gridpoints_converged"] = fine
    result["tf_error_default"] = abs(default.tf - converged.tf) / converged.tf
    log(f"  {name}: reference done")
    return result


def bench_large(name: str, task_file: Path, n: int, memory: bool, log) -> dict:
    """One plan of ``task_file`` on ``n`` gridpoints (after a warm-up at 1000) and stock toppra on its samples, with peak memory."""
    run_ours(task_file, 1000)
    ours, plan, task = untimed_gc(run_ours, task_file, n)
    stock = untimed_gc(run_stock, stock_inputs(plan, task))
    entry = {"case": name, "gridpoints": n, "ours": ours, "stock": stock, "tf": plan.tf, "ratio_total": ours["plan"] / stock["total"]}
    del plan
    if memory:
        entry["peak_mb"] = {"ours": peak_mb(lambda: run_ours(task_file, n))}
    log(f"  {name} {n}: done")
    return entry


#: What a fresh process pays before and for its first plan: each snippet runs in a new interpreter
#: and prints the seconds it measured itself (imports before ``T = ...`` are not in it).
STARTUP = {
    "import_pinocchio_toppra": "import time; T = time.perf_counter(); import pinocchio, toppra",
    "import_pinocchio": "import time; T = time.perf_counter(); import pinocchio",
    "import_toppra": "import time; T = time.perf_counter(); import toppra",
    "import_numba": "import pinocchio, toppra, time; T = time.perf_counter(); import numba",
    "load_kernels_cached": (
        "import pinocchio, toppra, time; from toppra_contact.planning import passes; T = time.perf_counter(); "
        "passes.load_kernels()"
    ),
    "first_plan": (
        "import time; from toppra_contact import load_task, plan_contour; T = time.perf_counter(); "
        "plan_contour(load_task({task!r}))"
    ),
    "first_plan_compiled": (
        "import time; from toppra_contact import load_task, plan_contour; from toppra_contact.planning import passes; "
        "T = time.perf_counter(); passes.use_compiled(True); plan_contour(load_task({task!r}))"
    ),
}


def bench_startup(task_file: Path, repeat: int, log) -> dict:
    """Medians over ``repeat`` fresh processes of each :data:`STARTUP` snippet (in turns), and one compile from an empty cache."""
    import subprocess
    import tempfile

    def once(code: str, env=None) -> float:
        out = subprocess.run(
            [sys.executable, "-c", code.format(task=str(task_file)) + "; print(time.perf_counter() - T)"],
            capture_output=True, text=True, check=True, env=env,
        )
        return float(out.stdout.strip().splitlines()[-1])

    times: dict[str, list[float]] = {name: [] for name in STARTUP}
    for _ in range(repeat):
        for name, code in STARTUP.items():
            times[name].append(once(code))
    result = {name: statistics.median(values) for name, values in times.items()}
    with tempfile.TemporaryDirectory() as cache:  # numba compiles into an empty cache
        result["compile_kernels"] = once(STARTUP["load_kernels_cached"], {**os.environ, "NUMBA_CACHE_DIR": cache})
    log("  start-up: done")
    return result


def machine() -> dict[str, str]:
    cpu = platform.processor() or "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    versions = {}
    for package in ("toppra", "pin", "numpy", "numba", "example-robot-data"):
        try:
            versions[package] = metadata.version(package)
        except metadata.PackageNotFoundError:
            versions[package] = "not installed"
    threads = os.environ.get("OPENBLAS_NUM_THREADS", "default")
    return {"nproc": str(os.cpu_count()), "cpu": cpu, "python": platform.python_version(), "blas_threads": threads, **versions}


def table(results: dict, counts: list[int]) -> str:
    def ms(x: float, width: int = 7) -> str:
        return f"{1e3 * x:{width}.1f}"

    lines = []
    for name, res in results.items():
        runs = ", ".join(f"{res[str(n)]['runs']} at {n}" for n in counts)
        lines.append(f"\n{name}  (milliseconds, medians of runs: {runs} gridpoints)")
        lines.append(
            f"{'gridpoints':>10} {'path':>7} {'IK':>7} {'constr':>7} {'solve':>7} {'checks':>7} {'plan':>7}"
            f" {'sampling':>8} | {'stock c.':>8} {'stock s.':>8} | {'comp. c.':>8} {'comp. s.':>8} |"
            f" {'r_solve':>7} {'r_check':>7} {'r_total':>7}"
            f" {'MB ours':>8} {'MB stock':>8}"
        )
        for n in counts:
            e = res[str(n)]
            o, s = e["ours"], e["stock"]
            mem = e.get("peak_mb", {})
            lines.append(
                f"{n:>10} {ms(o['path'])} {ms(o['inverse_kinematics'])} {ms(o['constraints'])} {ms(o['solve'])}"
                f" {ms(o['checks'])} {ms(o['plan'])} {ms(o['sampling'], 8)} | {ms(s['constraints'], 8)}"
                f" {ms(s['solve'], 8)} | {ms(e['stock_compiled']['constraints'], 8)} {ms(e['stock_compiled']['solve'], 8)} |"
                f" {e['ratio_solve']:7.2f} {e['ratio_checked']:7.2f} {e['ratio_total']:7.2f}"
                f" {mem.get('ours', float('nan')):8.1f} {mem.get('stock', float('nan')):8.1f}"
            )
        if "exponent" in res:
            lines.append(
                f"  cost exponent (fitted over all counts): plan {res['exponent']:.2f}, constraints + solve "
                f"{res['exponent_solve']:.2f}; plan between the two largest counts {res['exponent_tail']:.2f}"
            )
        lines.append(
            f"  default plan: {res['gridpoints_default']} gridpoints, tf = {res['tf_default']:.6f} s; "
            f"{res['gridpoints_converged']} gridpoints: {res['tf_converged']:.6f} s; "
            f"error {100 * res['tf_error_default']:.4f} %"
        )
    return "\n".join(lines)


# --- CAM input at any size (issue 26): one arc in more and more rows, planned as a process ----------------

#: The arc of ``--cam-rows``: the circle 0.6 rad from the top of the Panda's ball (the ring's ball, centre and radius),
#: 2.8 rad of it (0.237 m), rows of x, y, z, nx, ny, nz to 1e-9 m as CAM writes them; planned as the ring's
#: second-order comparison (docs/examples/panda_polish_ring_second_order.toml: the URDF's limits only).
CAM_ARC = {"centre": (0.55, 0.0, 0.10), "radius": 0.15, "polar": 0.6, "half_span": 1.4}
ROOT = Path(__file__).resolve().parents[1]


def write_cam_arc(folder: Path, rows: int) -> Path:
    """The ring task (its second-order comparison) with its curve replaced by the arc in ``rows`` rows; returns the task file."""
    centre, radius = np.array(CAM_ARC["centre"]), CAM_ARC["radius"]
    psi = np.linspace(-CAM_ARC["half_span"], CAM_ARC["half_span"], rows)
    polar = CAM_ARC["polar"]
    normals = np.column_stack([np.sin(polar) * np.cos(psi), np.sin(polar) * np.sin(psi), np.full(rows, np.cos(polar))])
    with open(folder / f"arc{rows}.csv", "w") as stream:
        stream.write("x,y,z,nx,ny,nz\n")
        np.savetxt(stream, np.column_stack([centre + radius * normals, normals]), fmt="%.9f", delimiter=",")
    text = (ROOT / "docs" / "examples" / "panda_polish_ring_second_order.toml").read_text()
    text = text.replace('"../../robots/panda/polish_ring.csv"', f'"arc{rows}.csv"')
    (folder / f"arc{rows}.toml").write_text(text)
    return folder / f"arc{rows}.toml"


#: The command line's main(), then the process's own peak resident set (VmHWM) on stderr: ru_maxrss of a
#: child counts the parent's pages at the fork (this benchmark has Pinocchio and toppra loaded).
#: Its processor time (user + system) too: on a shared machine far steadier than the wall time.
PEAK_WRAPPER = (
    "import resource, sys\nfrom toppra_contact.cli import main\ncode = main(sys.argv[1:])\n"
    "use = resource.getrusage(resource.RUSAGE_SELF)\n"
    "print(use.ru_utime + use.ru_stime, next(l for l in open('/proc/self/status') if l.startswith('VmHWM')),"
    " file=sys.stderr)\nsys.exit(code)"
)


def plan_process(task: Path) -> tuple[float, float, dict, float]:
    """``toppra-contact plan TASK --json`` as a process: wall time (s), its own peak resident set (MB), its JSON,
    its processor time (s)."""
    import subprocess

    start = time.perf_counter()
    res = subprocess.run([sys.executable, "-c", PEAK_WRAPPER, "plan", str(task), "--json"], capture_output=True, text=True)
    wall = time.perf_counter() - start
    if res.returncode != 0:
        raise RuntimeError(f"plan {task} failed: {res.stderr}")
    cpu, _, peak, _ = res.stderr.split()[-4:]  # "CPU VmHWM: N kB"
    return wall, float(peak) / 1024, json.loads(res.stdout), float(cpu)


def bench_cam_rows(rows: list[int], repeat: int, log) -> dict:
    """For each row count, ``repeat`` plans of the arc as processes (the counts taking turns): medians."""
    import tempfile

    runs: dict[int, list[tuple[float, float, dict, float]]] = {n: [] for n in rows}
    with tempfile.TemporaryDirectory() as folder:
        tasks = {n: write_cam_arc(Path(folder), n) for n in rows}
        for k in range(repeat):
            for n in rows if k % 2 == 0 else rows[::-1]:
                runs[n].append(plan_process(tasks[n]))
                log(f"cam rows {n}: run {k + 1}: {runs[n][-1][0]:.2f} s, CPU {runs[n][-1][3]:.2f} s, {runs[n][-1][1]:.0f} MB")
    out = {}
    for n in rows:
        summary = runs[n][0][2]
        curve = summary["contacts"][0].get("curve", {})
        out[str(n)] = {
            "wall_s": statistics.median(r[0] for r in runs[n]),
            "cpu_s": statistics.median(r[3] for r in runs[n]),
            "peak_rss_mb": max(r[1] for r in runs[n]),
            "tf": summary["tf"],
            "failed_checks": summary["failed_checks"],
            "curve": curve,
        }
    first = out[str(rows[0])]
    for entry in out.values():
        entry["wall_ratio"] = entry["wall_s"] / first["wall_s"]
        entry["cpu_ratio"] = entry["cpu_s"] / first["cpu_s"]
        entry["tf_relative_difference"] = abs(entry["tf"] - first["tf"]) / first["tf"]
    return out


def cam_table(result: dict) -> str:
    lines = [
        "CAM curve of one arc in more rows: toppra-contact plan --json as a process (medians; peak RSS the largest)",
        f"{'rows':>8} {'wall s':>8} {'x first':>8} {'CPU s':>8} {'x first':>8} {'peak MB':>8} {'tf':>20} "
        f"{'|dtf|/tf':>9} {'intervals':>9} {'max dev m':>9}",
    ]
    for n, e in result.items():
        curve = e["curve"]
        lines.append(
            f"{n:>8} {e['wall_s']:>8.2f} {e['wall_ratio']:>8.2f} {e['cpu_s']:>8.2f} {e['cpu_ratio']:>8.2f} "
            f"{e['peak_rss_mb']:>8.0f} {e['tf']:>20.16g} "
            f"{e['tf_relative_difference']:>9.2g} {curve.get('intervals', '-'):>9} {curve.get('max_deviation', float('nan')):>9.2g}"
        )
    return "\n".join(lines)


def bench_third_order(task_file: Path, repeat: int, fine: int, log, warmup: bool = True) -> dict:
    """The third-order plan and the second-order one of the same task (without jerk and torque rate), at their
    default grids, ``repeat`` runs each taking turns (after a warm-up of each, unless not ``warmup``): medians."""
    task = load_task(task_file)
    second_task = dataclasses.replace(task, jerk_limit=None, torque_rate_limit=None)
    runs: dict[str, list[tuple[float, ContourPlan]]] = {"third_order": [], "second_order": []}
    tasks = {"third_order": task, "second_order": second_task}
    for name in tasks if warmup else ():
        untimed_gc(plan_contour, tasks[name])  # warm-up: imports, CasADi's code generation, caches
    for k in range(repeat):
        for name in tasks if k % 2 == 0 else list(tasks)[::-1]:
            gc.collect()
            gc.disable()
            try:
                start = time.perf_counter()
                plan = plan_contour(tasks[name])
                runs[name].append((time.perf_counter() - start, plan))
            finally:
                gc.enable()
            log(f"third order: {name} run {k + 1}: {runs[name][-1][0]:.2f} s, tf {plan.tf:.6f} s")
    third = [plan for _, plan in runs["third_order"]]
    iterations = [sum(p.iterations for p in plan.solver) for plan in third]
    coarse = [sum(p.iterations for p in plan.coarse_solver) for plan in third]
    coarse_s = [sum(p.seconds + p.setup_seconds for p in plan.coarse_solver) for plan in third]
    out = {
        "task": str(task_file.relative_to(ROOT)),
        "gridpoints": int(third[0].gridpoints.size),
        "plan_s": statistics.median(t for t, _ in runs["third_order"]),
        "second_order_plan_s": statistics.median(t for t, _ in runs["second_order"]),
        "program_s": statistics.median(plan.solve_seconds for plan in third),
        "iterations": statistics.median(iterations),
        "per_iteration_ms": 1e3 * statistics.median(p.solve_seconds / n for p, n in zip(third, iterations)),
        # the coarse solve that places the fine grid and starts it (part of plan_s, not of program_s)
        "coarse_program_s": statistics.median(coarse_s),
        "coarse_iterations": statistics.median(coarse),
        "coarse_per_iteration_ms": 1e3 * statistics.median(t / n for t, n in zip(coarse_s, coarse)) if all(coarse) else 0.0,
        "tf": third[0].tf,
        "tf_second_order": runs["second_order"][0][1].tf,
    }
    out["ratio"] = out["plan_s"] / out["second_order_plan_s"]
    if fine:
        reference = plan_contour(task, fine)
        out["tf_fine"] = reference.tf
        out["fine_gridpoints"] = fine
        out["tf_error_default"] = abs(out["tf"] - reference.tf) / reference.tf
    return out


def third_order_table(e: dict) -> str:
    line = (
        f"third order, {e['task']} ({e['gridpoints']} gridpoints): plan {e['plan_s']:.2f} s (program {e['program_s']:.2f} s, "
        f"{e['iterations']:.0f} iterations, {e['per_iteration_ms']:.1f} ms each; the coarse solve before it "
        f"{e['coarse_program_s']:.2f} s, {e['coarse_iterations']:.0f} iterations, {e['coarse_per_iteration_ms']:.1f} ms each); "
        f"second-order plan "
        f"{e['second_order_plan_s']:.2f} s; ratio {e['ratio']:.1f} (issue 22: under 10); tf {e['tf']:.9f} s "
        f"(second order {e['tf_second_order']:.6f} s)"
    )
    if "tf_fine" in e:
        line += f"; |tf - tf({e['fine_gridpoints']})| / tf {e['tf_error_default']:.2g}"
    return line


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--cases", nargs="+", choices=sorted(CASES), default=list(CASES))
    parser.add_argument("--gridpoints", nargs="+", type=int, default=[100, 1000, 10000])
    parser.add_argument("--repeat", type=int, default=9, help=f"timed runs per case and gridpoint count (more below {FULL_RUN_POINTS} gridpoints)")
    parser.add_argument("--fine", type=int, default=20000, help="even gridpoints of the converged reference")
    parser.add_argument("--json", action="store_true", help="print one JSON object (case -> gridpoints -> ...)")
    parser.add_argument("--no-memory", action="store_true", help="skip the peak-memory runs")
    parser.add_argument("--large", type=int, default=LARGE[1], help=f"gridpoints of the one large {LARGE[0]} plan (0: none)")
    parser.add_argument("--startup", type=int, default=5, help="fresh processes per start-up figure (0: none)")
    parser.add_argument("--cam-rows", nargs="+", type=int, metavar="N",
                        help="instead: plan one arc given in N rows (e.g. 2000 200000) as processes, --repeat times each")
    parser.add_argument("--third-order", type=int, metavar="N",
                        help="instead: the shipped Franka task's third-order and second-order plans, N runs each")
    parser.add_argument("--third-order-fine", type=int, default=3000, metavar="N",
                        help="gridpoints of --third-order's converged reference (0: none)")
    parser.add_argument("--no-warmup", action="store_true", help="--third-order: no untimed first plan of each")
    args = parser.parse_args(argv)
    logging.getLogger("toppra").setLevel(logging.ERROR)
    counts = sorted(args.gridpoints)
    log = lambda text: print(text, file=sys.stderr, flush=True)  # noqa: E731
    if args.cam_rows:
        cam = bench_cam_rows(args.cam_rows, args.repeat, log)
        print(json.dumps(cam, indent=2) if args.json else cam_table(cam))
        return 0
    if args.third_order:
        third = bench_third_order(THIRD_ORDER, args.third_order, args.third_order_fine, log, not args.no_warmup)
        print(json.dumps(third, indent=2) if args.json else third_order_table(third))
        return 0
    # a process that plans many: the compiled kernels loaded once (what a batch worker does), before any timing
    passes.load_kernels()
    results = {
        name: bench_case(name, CASES[name], counts, args.repeat, args.fine, not args.no_memory, log)
        for name in args.cases
    }
    if args.large:
        results["large"] = bench_large(LARGE[0], CASES[LARGE[0]], args.large, not args.no_memory, log)
    if args.startup:
        results["startup"] = bench_startup(CASES[LARGE[0]], args.startup, log)
    if args.json:
        print(json.dumps(results, indent=2))
    else:
        info = machine()
        print(
            f"machine: {info['nproc']} x {info['cpu']}, Python {info['python']}, toppra {info['toppra']}, "
            f"pin {info['pin']}, numpy {info['numpy']}, example-robot-data {info['example-robot-data']}, "
            f"BLAS threads {info['blas_threads']}; "
            f"peak RSS {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MB"
        )
        print(table({k: v for k, v in results.items() if k in CASES}, counts))
        if "large" in results:
            e = results["large"]
            o = e["ours"]
            print(
                f"\n{e['case']} on {e['gridpoints']} gridpoints, one run (s): path {o['path']:.3f}, IK "
                f"{o['inverse_kinematics']:.3f}, constraints {o['constraints']:.3f}, solve {o['solve']:.3f}, checks "
                f"{o['checks']:.3f}, plan {o['plan']:.3f}, sampling {o['sampling']:.3f}; stock toppra "
                f"{e['stock']['total']:.3f} (solve {e['stock']['solve']:.3f}); peak "
                f"{e.get('peak_mb', {}).get('ours', float('nan')):.0f} MB (tracemalloc)"
            )
        if "startup" in results:
            print("\nfresh process, medians (s): " + ", ".join(f"{k} {v:.3f}" for k, v in results["startup"].items()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
