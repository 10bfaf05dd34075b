"""`v2v-sim bench`: how fast the co-simulation runs, against SUMO alone and against TraCI.

Every figure is the median of several repetitions after a warm-up, and every comparison is a ratio
of figures taken in the same process run, interleaved, because the machines are shared and noisy.
Nothing here asserts a time: CI runs `--quick` as a smoke check only.
"""

from __future__ import annotations

import collections
import contextlib
import dataclasses
import json
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from scenarios.bench.crowd import CrowdSpec, run_crowd
from scenarios.bench.targets import evaluate, targets_table
from scenarios.config import MPH_TO_MPS, RunConfig, apply_overrides
from scenarios.loop import StepTimer
from scenarios.paper.run import run_paper_scene
from scenarios.paper.timeline import AV_ID, paper_routes_xml, paper_timeline
from scenarios.sumo.adapter import SumoOptions, SumoSession
from sumo_net import build_network, read_geometry
from v2v_controller.units import LANE_WIDTH_12FT_M, PED_SPEED_MPS
from v2v_controller.world import WorldSnapshot

# Targets of the performance issue (checked and printed, never asserted).
TARGET_COSIM_OVER_BARE = 0.25
TARGET_LIBSUMO_OVER_TRACI = 5.0
TARGET_CONTROLLER_OVER_SUMO = 2.0
TARGET_SCALING_200_TO_1000 = 6.0
TARGET_SWEEP_WALL_S = 10.0
STEP_S = RunConfig().run.step_length_s
"""The crowded road's step (the runs' default, 0.02 s, the paper's control period)."""


@dataclass(frozen=True)
class BenchPlan:
    """How much to measure: repetitions of the paper scene, vehicle counts and steps of the scaling
    series, and the sweep's speeds (None: the whole paper sweep).
    """

    paper_repetitions: int = 7
    scaling_vehicles: tuple[int, ...] = (200, 500, 1000)
    scaling_steps: int = 150
    scaling_repetitions: int = 5
    sweep_speeds: str | None = None
    density_sizes: tuple[tuple[int, int], ...] = ((250, 5), (500, 10), (1000, 20), (2000, 40))
    density_steps: int = 250
    density_repetitions: int = 3
    channel_size: tuple[int, int] = (1000, 20)
    channel_repetitions: int = 3
    throughput_density_runs: int = 6
    throughput_paper_runs: int = 26

    @classmethod
    def quick(cls) -> BenchPlan:
        """A smoke check in a few seconds: every part runs, the numbers mean little."""
        return cls(
            paper_repetitions=1,
            scaling_vehicles=(200,),
            scaling_steps=10,
            scaling_repetitions=1,
            sweep_speeds="45",
            density_sizes=((250, 5),),
            density_steps=10,
            density_repetitions=1,
            channel_size=(200, 4),
            channel_repetitions=1,
            throughput_density_runs=1,
            throughput_paper_runs=2,
        )


def _bare_paper_steps_per_s(config: RunConfig, steps: int) -> float:
    """SUMO alone on the paper scene's network and routes: `steps` calls of simulationStep.

    The AV is pinned at its cruise speed with one call, so the traffic is the co-simulation's
    until braking; no pedestrian is placed (that is the controller's doing).
    """
    net_path = build_network(config.road)
    geometry = read_geometry(net_path)
    timeline = paper_timeline(config, geometry)
    routes = paper_routes_xml(config, geometry, timeline)
    with SumoSession(net_path, routes, SumoOptions(config.run.step_length_s, config.run.seed)) as sim:
        sim.step()
        sim.set_speed(AV_ID, timeline.av_speed_mps)
        step = sim.api.simulationStep
        started = time.perf_counter()
        for _ in range(steps - 1):
            step()
        return (steps - 1) / (time.perf_counter() - started)


def bench_paper(repetitions: int, progress: Callable[[str], None]) -> dict[str, Any]:
    """Steps per second of the paper scene (45 mph, v2v): bare libsumo, co-simulation on libsumo
    and on TraCI, interleaved, medians over `repetitions` after one warm-up of each.
    """
    config = apply_overrides(RunConfig(), {"scene": {"av_speed_mph": 45.0}, "run": {"strategy": "v2v"}})
    warm = run_paper_scene(config)
    steps = len(warm.series)
    run_paper_scene(config, backend="traci")
    _bare_paper_steps_per_s(config, steps)
    bare, cosim, traci = [], [], []
    for rep in range(repetitions):
        progress(f"paper scene {rep + 1}/{repetitions}")
        bare.append(_bare_paper_steps_per_s(config, steps))
        cosim.append(steps / run_paper_scene(config).loop_wall_s)
        traci.append(steps / run_paper_scene(config, backend="traci").loop_wall_s)
    result = {
        "steps": steps,
        "repetitions": repetitions,
        "bare_libsumo_steps_per_s": statistics.median(bare),
        "cosim_libsumo_steps_per_s": statistics.median(cosim),
        "cosim_traci_steps_per_s": statistics.median(traci),
    }
    # Ratios of paired repetitions (same moment, same machine load), then their median.
    result["cosim_over_bare"] = statistics.median(c / b for c, b in zip(cosim, bare, strict=True))
    result["cosim_loop_us_per_step"] = 1e6 / result["cosim_libsumo_steps_per_s"]
    result["libsumo_over_traci"] = statistics.median(c / t for c, t in zip(cosim, traci, strict=True))
    return result


@contextlib.contextmanager
def timed_methods(
    parts: dict[str, float],
    targets: list[tuple[Any, str, str]],
    clock: Callable[[], float] = time.perf_counter,
) -> Iterator[None]:
    """Temporarily wrap methods (owner, name, label) so that their time by `clock` (wall time by
    default; time.thread_time for CPU) adds up in `parts[label]`."""
    originals = [(owner, name, getattr(owner, name)) for owner, name, _ in targets]

    def wrapper(method: Callable[..., Any], label: str) -> Callable[..., Any]:
        def timed(*args: Any, **kwargs: Any) -> Any:
            started = clock()
            try:
                return method(*args, **kwargs)
            finally:
                parts[label] += clock() - started

        return timed

    try:
        for (owner, name, label), (_, _, method) in zip(targets, originals, strict=True):
            setattr(owner, name, wrapper(method, label))
        yield
    finally:
        for owner, name, method in originals:
            setattr(owner, name, method)


def profile_paper(repetitions: int = 3) -> dict[str, float]:
    """Where a co-simulation step of the paper scene goes (us per step, best of `repetitions`):
    SUMO's step, reading the snapshot, sensing, V2V, deciding, and the rest of the loop (recording,
    commands, the pedestrian's placement). The wrappers add about 0.3 us per call.
    """
    from v2v_controller.channel import V2VChannel
    from v2v_controller.controller import AVController
    from v2v_controller.sensing import SensorSet

    config = apply_overrides(RunConfig(), {"scene": {"av_speed_mph": 45.0}, "run": {"strategy": "v2v"}})
    run_paper_scene(config)
    best: dict[str, float] | None = None
    for _ in range(repetitions):
        parts: dict[str, float] = collections.defaultdict(float)
        targets = [
            (SumoSession, "step", "SUMO step (simulationStep + getTime)"),
            (SumoSession, "snapshot", "read state (subscriptions -> snapshot)"),
            (SensorSet, "observe", "sensing (sight lines, trackers)"),
            (V2VChannel, "broadcast_many", "V2V send"),
            (V2VChannel, "deliver", "V2V receive"),
            (AVController, "decide", "decide (TTC, pressure, brake)"),
        ]
        with timed_methods(parts, targets):
            result = run_paper_scene(config)
        steps = len(result.series)
        row = {label: 1e6 * parts[label] / steps for _, _, label in targets}
        row["rest of the loop (record, commands, pedestrian)"] = 1e6 * result.loop_wall_s / steps - sum(
            row.values()
        )
        row["whole loop"] = 1e6 * result.loop_wall_s / steps
        if best is None or row["whole loop"] < best["whole loop"]:
            best = row
    assert best is not None
    return best


def bench_scaling(
    vehicles: tuple[int, ...], steps: int, repetitions: int, progress: Callable[[str], None]
) -> list[dict[str, Any]]:
    """The crowded road at each vehicle count: SUMO alone (same scene, same pedestrian moves) and
    the full co-simulation, interleaved; ms per step as medians over steps, then over repetitions.

    controller_ms_per_step = co-simulation loop - SUMO alone: everything the co-simulation adds,
    including what the adapter's commands and reads add to SUMO's step.
    Also reported: the best repetition of each, and the co-simulation's own steps split into SUMO's
    step and the rest (a split that machine noise between runs cannot skew).
    """
    rows = []
    for count in vehicles:
        spec = CrowdSpec(vehicles=count)
        run_crowd(spec, steps=5, warmup_steps=5, controller=False)  # warm-up: network build, caches
        sumo_ms, loop_ms, inside_ms, beside_ms = [], [], [], []
        last = None
        for rep in range(repetitions):
            progress(f"scaling {count} vehicles {rep + 1}/{repetitions}")
            bare = run_crowd(spec, steps=steps, controller=False, step_length_s=STEP_S)
            full = run_crowd(spec, steps=steps, step_length_s=STEP_S)
            sumo_ms.append(1e3 * statistics.median(bare.sumo_step_s))
            loop_ms.append(1e3 * statistics.median(full.loop_step_s))
            inside_ms.append(1e3 * statistics.median(full.sumo_step_s))
            # The same steps split in two: SUMO's step, and the rest of the loop (measured together,
            # so immune to the machine's slow and fast phases between runs).
            beside_ms.append(
                1e3
                * statistics.median(
                    loop - sumo for loop, sumo in zip(full.loop_step_s, full.sumo_step_s, strict=True)
                )
            )
            last = full
        assert last is not None
        sumo = statistics.median(sumo_ms)
        added = [loop - bare for loop, bare in zip(loop_ms, sumo_ms, strict=True)]
        controller = statistics.median(added)
        ratios = [a / b for a, b in zip(added, sumo_ms, strict=True)]
        rows.append(
            {
                "vehicles": count,
                "pedestrians": last.pedestrians,
                "avs": last.avs,
                "road_length_m": spec.road().length_m,
                "steps": steps,
                "repetitions": repetitions,
                "sumo_ms_per_step": sumo,
                "controller_ms_per_step": controller,
                "controller_over_sumo": statistics.median(ratios),
                "controller_over_sumo_min_max": [min(ratios), max(ratios)],
                "cosim_loop_ms_per_step": statistics.median(loop_ms),
                "best_of_repetitions": {
                    "sumo_ms_per_step": min(sumo_ms),
                    "cosim_loop_ms_per_step": min(loop_ms),
                    "controller_ms_per_step": min(loop_ms) - min(sumo_ms),
                },
                "split_within_cosim": {
                    "sumo_step_ms": statistics.median(inside_ms),
                    "rest_of_loop_ms": statistics.median(beside_ms),
                    "rest_over_sumo_step": statistics.median(
                        b / i for b, i in zip(beside_ms, inside_ms, strict=True)
                    ),
                },
                "vehicles_read_per_step": statistics.mean(last.vehicles_read),
                # What users compare across co-simulators: simulated seconds per wall second.
                "sim_s_per_wall_s": STEP_S / (1e-3 * statistics.median(loop_ms)),
                "detections_per_step": last.detections / steps,
                "messages_per_step": last.messages_delivered / steps,
                "brake_decisions_per_step": last.brake_decisions / steps,
            }
        )
    return rows


DENSITY_BENCH_SPEED_MPH = 30.0
DENSITY_BENCH_FLOW = 1800.0
DENSITY_BENCH_WARMUP_S = 15.0


def density_bench_config(vehicles: int, pedestrians: int, steps: int) -> RunConfig:
    """A density run with about `vehicles` on the road at once (1800 veh/h/lane at 30 mph: 149
    vehicles per km over the four lanes, so the road is as long as that takes) and `pedestrians`
    crossings, each with one pedestrian walking on average (Poisson arrivals at one per walk time);
    10 % AVs, half the rest equipped, height-aware sensors. Runs the warm-up, the `steps` measured
    steps, and one walk time more: pedestrians start only while they can finish, so without that
    tail the crossings would empty during the measured steps.
    """
    speed_mps = DENSITY_BENCH_SPEED_MPH * MPH_TO_MPS
    per_m = 4 * DENSITY_BENCH_FLOW / 3600.0 / speed_mps
    length_m = round(vehicles / per_m + 200.0, 1)
    xs = [round(length_m * (k + 0.5) / pedestrians, 1) for k in range(pedestrians)]
    walk_s = (4 * LANE_WIDTH_12FT_M + 2.0) / PED_SPEED_MPS  # kerb to kerb plus a metre of sidewalk each side
    return apply_overrides(
        RunConfig(),
        {
            "run": {"scenario": "density", "seed": 1},
            "scene": {"av_speed_mph": DENSITY_BENCH_SPEED_MPH},
            "road": {"length_m": length_m, "crossing_x_m": xs[0], "extra_crossings_x_m": xs[1:]},
            "sensor": {"mount_height_m": 1.3},
            "density": {
                "flow_veh_per_h_per_lane": DENSITY_BENCH_FLOW,
                "ped_rate_per_h": 3600.0 / walk_s,
                "ped_start_s": 0.0,
                "duration_s": DENSITY_BENCH_WARMUP_S + steps * 0.02 + walk_s,
            },
        },
    )


def _collect(into: list[tuple[float, float, int, int]], cpu: list[float] | None = None) -> StepTimer:
    """A StepTimer that keeps (SUMO's step s, the whole step s, vehicles read, pedestrians read),
    and in `cpu` the thread's CPU time (s) at the end of each step: consecutive differences are
    each step's CPU, which other processes on a shared machine disturb less than wall time."""

    def timer(sumo_s: float, total_s: float, snapshot: WorldSnapshot | None) -> None:
        read = (len(snapshot.vehicles), len(snapshot.pedestrians)) if snapshot is not None else (0, 0)
        into.append((sumo_s, total_s, *read))
        if cpu is not None:
            cpu.append(time.thread_time())

    return timer


def _cpu_ms_per_step(cpu: list[float], first: int, steps: int) -> float:
    """Mean thread CPU (ms) per step over steps first .. first + steps - 1 (from the samples at
    each step's end; the step before `first` ends where the first one starts)."""
    first = max(first, 1)
    last = min(first + steps, len(cpu)) - 1
    return 1e3 * (cpu[last] - cpu[first - 1]) / max(last - first + 1, 1)


def bench_density(
    sizes: tuple[tuple[int, int], ...], steps: int, repetitions: int, progress: Callable[[str], None]
) -> list[dict[str, Any]]:
    """The density scenario at each (vehicles, pedestrians): SUMO alone on the same traffic and
    pedestrian moves, and the full co-simulation, interleaved; ms per step after the warm-up as
    medians over steps, then over repetitions (as bench_scaling).
    """
    from scenarios.density.run import run_density, run_sumo_alone

    rows = []
    for vehicles, pedestrians in sizes:
        config = density_bench_config(vehicles, pedestrians, steps)
        warm = round(DENSITY_BENCH_WARMUP_S / config.run.step_length_s)
        sumo_ms, loop_ms, inside_ms, beside_ms, read = [], [], [], [], []
        sumo_cpu, cosim_cpu = [], []
        present: list[int] = []
        walking: list[float] = []
        for rep in range(repetitions):
            progress(f"density {vehicles} vehicles, {pedestrians} crossings {rep + 1}/{repetitions}")
            bare: list[tuple[float, float, int, int]] = []
            full: list[tuple[float, float, int, int]] = []
            bare_cpu: list[float] = []
            full_cpu: list[float] = []
            run_sumo_alone(config, timer=_collect(bare, bare_cpu))
            result = run_density(config, timer=_collect(full, full_cpu))
            sumo_cpu.append(_cpu_ms_per_step(bare_cpu, warm, steps))
            cosim_cpu.append(_cpu_ms_per_step(full_cpu, warm, steps))
            bare, full = bare[warm : warm + steps], full[warm : warm + steps]
            sumo_ms.append(1e3 * statistics.median(b[0] for b in bare))
            loop_ms.append(1e3 * statistics.median(f[1] for f in full))
            inside_ms.append(1e3 * statistics.median(f[0] for f in full))
            beside_ms.append(1e3 * statistics.median(f[1] - f[0] for f in full))
            read.append(statistics.mean(f[2] for f in full))
            walking.append(statistics.mean(f[3] for f in full))
            present.append(int(result.summary["max_vehicles"]))
            summary = result.summary
        added = [loop - bare for loop, bare in zip(loop_ms, sumo_ms, strict=True)]
        ratios = [a / b for a, b in zip(added, sumo_ms, strict=True)]
        cpu_added = [c - b for c, b in zip(cosim_cpu, sumo_cpu, strict=True)]
        cpu_ratios = [a / b for a, b in zip(cpu_added, sumo_cpu, strict=True)]
        rows.append(
            {
                "vehicles_target": vehicles,
                "crossings": pedestrians,
                "max_vehicles": max(present),
                "pedestrians_crossed": int(summary["pedestrians"]),
                "pedestrians_walking_per_step": statistics.mean(walking),
                "avs": int(summary["avs_seen"]),
                "road_length_m": config.road.length_m,
                "steps": steps,
                "repetitions": repetitions,
                "sumo_ms_per_step": statistics.median(sumo_ms),
                "controller_ms_per_step": statistics.median(added),
                "controller_over_sumo": statistics.median(ratios),
                "controller_over_sumo_min_max": [min(ratios), max(ratios)],
                "cosim_loop_ms_per_step": statistics.median(loop_ms),
                "split_within_cosim": {
                    "sumo_step_ms": statistics.median(inside_ms),
                    "rest_of_loop_ms": statistics.median(beside_ms),
                },
                "vehicles_read_per_step": statistics.mean(read),
                "sim_s_per_wall_s": config.run.step_length_s / (1e-3 * statistics.median(loop_ms)),
                # Thread CPU (the same process, interleaved): what a sweep's worker pays.
                "sumo_cpu_ms_per_step": statistics.median(sumo_cpu),
                "cosim_cpu_ms_per_step": statistics.median(cosim_cpu),
                "controller_cpu_ms_per_step": statistics.median(cpu_added),
                "controller_cpu_over_sumo": statistics.median(cpu_ratios),
                "sim_s_per_cpu_s": config.run.step_length_s / (1e-3 * statistics.median(cosim_cpu)),
            }
        )
    return rows


TARGET_ITS_G5_OVERHEAD = 0.20
"""Issue 24: the its_g5 channel adds at most 20 % to the density step time."""


def bench_channel(
    size: tuple[int, int], steps: int, repetitions: int, progress: Callable[[str], None]
) -> dict[str, Any]:
    """The density bench scene (density_bench_config) with the abstract link and with its_g5,
    interleaved: CPU time per step of the whole run (process CPU, which other processes on a shared
    machine disturb less than wall time), and wall ms per step over the measured steps. Means, not
    medians: its_g5 works on its 100 ms checks (one step in five), which a median over steps would
    hide. The PDR table is built before any timing (once per process, ~1 s; a sweep's worker
    builds it once)."""
    from scenarios.density.run import run_density
    from v2v_controller.its_g5 import RadioConfig, pdr_table

    vehicles, crossings = size
    base = density_bench_config(vehicles, crossings, steps)
    warm = round(DENSITY_BENCH_WARMUP_S / base.run.step_length_s)
    pdr_table(RadioConfig(tx_power_dbm=base.v2v.tx_power_dbm, data_rate_mbps=base.v2v.data_rate_mbps))
    window: dict[str, list[float]] = {"abstract": [], "its_g5": []}
    cpu: dict[str, list[float]] = {"abstract": [], "its_g5": []}
    summary: dict[str, Any] = {}
    for rep in range(repetitions):
        for model in window:
            progress(f"channel cost, {vehicles} vehicles, {model} {rep + 1}/{repetitions}")
            config = dataclasses.replace(base, v2v=dataclasses.replace(base.v2v, model=model))
            full: list[tuple[float, float, int, int]] = []
            started = time.process_time()
            result = run_density(config, timer=_collect(full))
            cpu[model].append(1e3 * (time.process_time() - started) / len(full))
            window[model].append(1e3 * statistics.fmean(f[1] for f in full[warm : warm + steps]))
            if model == "its_g5":
                summary = result.summary
    ratios = [g / a for a, g in zip(cpu["abstract"], cpu["its_g5"], strict=True)]
    return {
        "vehicles_target": vehicles,
        "max_vehicles": int(summary["max_vehicles"]),
        "steps": steps,
        "repetitions": repetitions,
        "abstract_cpu_ms_per_step": statistics.median(cpu["abstract"]),
        "its_g5_cpu_ms_per_step": statistics.median(cpu["its_g5"]),
        "its_g5_over_abstract": statistics.median(ratios),
        "its_g5_over_abstract_min_max": [min(ratios), max(ratios)],
        "abstract_window_ms_per_step": statistics.median(window["abstract"]),
        "its_g5_window_ms_per_step": statistics.median(window["its_g5"]),
        "cbr_mean": float(summary["cbr_mean"]),
        "dcc_interval_mean_s": float(summary["dcc_interval_mean_s"]),
    }


def profile_density(vehicles: int, crossings: int, steps: int) -> dict[str, float]:
    """Where a density co-simulation step goes in the bench's scene (density_bench_config), as
    profile_density_run."""
    return profile_density_run(density_bench_config(vehicles, crossings, steps))


def profile_density_run(config: RunConfig) -> dict[str, float]:
    """Where a step of one density run goes (ms per step over the whole run, warm-up included):
    SUMO's step, reading the snapshot, sensing, V2V send and
    receive, the AVs' decisions, the run's measures, and the rest. For a sweep's run: one of
    `resolve_sweep("density_power").configs()` (scenarios.sweeps.spec).
    """
    from scenarios.density.metrics import DensityMetrics
    from scenarios.density.run import run_density
    from v2v_controller.channel import V2VChannel
    from v2v_controller.controller import AVController
    from v2v_controller.sensing import SensorSet

    parts: dict[str, float] = collections.defaultdict(float)
    targets = [
        (SumoSession, "step", "SUMO step"),
        (SumoSession, "snapshot", "read state (getters and cull -> snapshot)"),
        (SensorSet, "observe", "sensing (sight lines, trackers)"),
        (V2VChannel, "broadcast_many", "V2V send"),
        (V2VChannel, "deliver", "V2V receive"),
        (AVController, "decide", "AV decisions (TTC, pressure, brake)"),
        (DensityMetrics, "observe", "the run's measures (TTCs, footprint gaps)"),
    ]
    totals: list[tuple[float, float, int, int]] = []
    with timed_methods(parts, targets):
        run_density(config, timer=_collect(totals))
    n = len(totals)
    row = {label: 1e3 * parts[label] / n for _, _, label in targets}
    whole = 1e3 * sum(t[1] for t in totals) / n
    row["rest of the loop"] = whole - sum(row.values())
    row["whole loop"] = whole
    return row


def bench_throughput(density_runs: int, paper_runs: int, progress: Callable[[str], None]) -> dict[str, Any]:
    """What a study costs: the first runs of the shipped density_power sweep and of the paper
    sweep, one after another in this process, as runs per hour of process CPU (a sweep's worker
    runs them so; the CPU hour is what a user's cores are booked for)."""
    import scenarios
    from scenarios.sweeps.spec import resolve_sweep

    result: dict[str, Any] = {}
    for name, count in (("density_power", density_runs), ("paper", paper_runs)):
        configs = resolve_sweep(name).configs()[:count]
        scenarios.run(configs[0])  # warm-up: imports, compiled kernels, the network
        started = time.process_time()
        for k, config in enumerate(configs):
            progress(f"throughput: {name} run {k + 1}/{len(configs)}")
            scenarios.run(config)
        cpu_s = time.process_time() - started
        result[f"{name}_runs"] = len(configs)
        result[f"{name}_cpu_s_per_run"] = cpu_s / len(configs)
        result[f"{name}_runs_per_cpu_hour"] = 3600.0 * len(configs) / cpu_s
    return result


def scaling_exponent(rows: list[dict[str, Any]], key: str = "controller_cpu_ms_per_step") -> float | None:
    """k in cost ~ vehicles^k: the least-squares slope of log cost on log vehicles (the vehicles
    present at most) over the sizes measured; None for fewer than two."""
    import numpy as np

    points = [(row["max_vehicles"], row[key]) for row in rows if row[key] > 0 and row["max_vehicles"] > 0]
    if len(points) < 2:
        return None
    x, y = np.log(np.array(points, dtype=float)).T
    return float(np.polyfit(x, y, 1)[0])


def bench_sweep(speeds: str | None, progress: Callable[[str], None]) -> dict[str, Any]:
    """Wall time of `v2v-sim sweep paper` (default jobs) in a fresh process, report included."""
    progress("sweep paper" + (f" --speeds {speeds}" if speeds else ""))
    with tempfile.TemporaryDirectory(prefix="v2v-bench-") as folder:
        command = [sys.executable, "-m", "scenarios.cli", "sweep", "paper", "--out", folder, "--quiet"]
        if speeds:
            command += ["--speeds", speeds]
        started = time.perf_counter()
        done = subprocess.run(command, capture_output=True, text=True, check=False)
        wall_s = time.perf_counter() - started
        if done.returncode != 0:
            raise RuntimeError(f"sweep failed ({done.returncode}): {done.stderr.strip()}")
        runs = sum(1 for _ in (Path(folder) / "runs").glob("*.parquet"))
    return {"sweep_paper_wall_s": wall_s, "sweep_paper_runs": runs}


def run_bench(plan: BenchPlan, progress: Callable[[str], None]) -> dict[str, Any]:
    """All three parts; the result as the JSON document `--json` writes."""
    paper = bench_paper(plan.paper_repetitions, progress)
    progress("paper scene profile")
    paper["profile_us_per_step"] = profile_paper(1 if plan == BenchPlan.quick() else 3)
    scaling = bench_scaling(plan.scaling_vehicles, plan.scaling_steps, plan.scaling_repetitions, progress)
    density = bench_density(plan.density_sizes, plan.density_steps, plan.density_repetitions, progress)
    if density:
        # The profile at ~1,000 vehicles (the targets' size) where measured, else the largest.
        largest = next((size for size in plan.density_sizes if size[0] == 1000), max(plan.density_sizes))
        progress(f"density profile, {largest[0]} vehicles")
        (row,) = [r for r in density if (r["vehicles_target"], r["crossings"]) == largest]
        row["profile_ms_per_step"] = profile_density(*largest, plan.density_steps)
    channel = bench_channel(plan.channel_size, plan.density_steps, plan.channel_repetitions, progress)
    sweep = bench_sweep(plan.sweep_speeds, progress)
    throughput = bench_throughput(plan.throughput_density_runs, plan.throughput_paper_runs, progress)
    result: dict[str, Any] = {
        "paper": paper,
        "scaling": scaling,
        "density": density,
        "channel": channel,
        "throughput": throughput,
        **sweep,
    }
    by_count = {row["vehicles"]: row for row in scaling}
    if 200 in by_count and 1000 in by_count:
        result["controller_growth_200_to_1000"] = (
            by_count[1000]["controller_ms_per_step"] / by_count[200]["controller_ms_per_step"]
        )
    result["density_scaling_exponent"] = scaling_exponent(density)
    result["quick"] = plan == BenchPlan.quick()
    result["machine"] = _machine()
    result["targets"] = evaluate(result)
    return result


def _machine() -> dict[str, Any]:
    """What the numbers were measured on."""
    import os
    import platform

    from analysis.io import package_versions

    return {
        "cores": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count(),
        "processor": platform.processor() or platform.machine(),
        "python": platform.python_version(),
        "eclipse-sumo": package_versions().get("eclipse-sumo"),
    }


def format_table(result: dict[str, Any]) -> str:
    """The measurements as a plain-text table, each with its target where the issue sets one."""
    paper = result["paper"]

    def verdict(ok: bool) -> str:
        return "meets target" if ok else "MISSES target"

    lines = [
        f"paper scene, 45 mph, {paper['steps']} steps, median of {paper['repetitions']}:",
        f"  bare libsumo            {paper['bare_libsumo_steps_per_s']:10.0f} steps/s",
        f"  co-simulation, libsumo  {paper['cosim_libsumo_steps_per_s']:10.0f} steps/s"
        f"  = {paper['cosim_over_bare']:.3f} x bare"
        f" (target >= {TARGET_COSIM_OVER_BARE}:"
        f" {verdict(paper['cosim_over_bare'] >= TARGET_COSIM_OVER_BARE)})",
        f"  co-simulation, TraCI    {paper['cosim_traci_steps_per_s']:10.0f} steps/s"
        f"  libsumo = {paper['libsumo_over_traci']:.1f} x TraCI"
        f" (target >= {TARGET_LIBSUMO_OVER_TRACI:g}:"
        f" {verdict(paper['libsumo_over_traci'] >= TARGET_LIBSUMO_OVER_TRACI)})",
        "  where a co-simulation step goes (us/step):",
        *(f"    {label:50s} {value:7.1f}" for label, value in paper["profile_us_per_step"].items()),
        "scaling (all vehicles sense and send, every 10th an AV, 10 pedestrians):",
        "  vehicles  road km  read/step  SUMO ms/step  controller ms/step  controller/SUMO",
    ]
    for row in result["scaling"]:
        lines.append(
            f"  {row['vehicles']:8d}  {row['road_length_m'] / 1000:7.1f}"
            f"  {row['vehicles_read_per_step']:9.0f}  {row['sumo_ms_per_step']:12.3f}"
            f"  {row['controller_ms_per_step']:18.3f}  {row['controller_over_sumo']:15.2f}"
        )
    lines.append("  the same co-simulation steps split (SUMO step inside the co-simulation | the rest):")
    for row in result["scaling"]:
        split = row["split_within_cosim"]
        lines.append(
            f"  {row['vehicles']:8d}  {split['sumo_step_ms']:8.3f} ms | {split['rest_of_loop_ms']:8.3f} ms"
            f"  = {split['rest_over_sumo_step']:.2f} x;  best repetitions: SUMO alone"
            f" {row['best_of_repetitions']['sumo_ms_per_step']:.3f} ms, controller"
            f" {row['best_of_repetitions']['controller_ms_per_step']:.3f} ms"
        )
    big = [row for row in result["scaling"] if row["vehicles"] == 1000]
    if big:
        ratio = big[0]["controller_over_sumo"]
        lines.append(
            f"  1000 vehicles: controller/SUMO {ratio:.2f}"
            f" (target <= {TARGET_CONTROLLER_OVER_SUMO:g}: {verdict(ratio <= TARGET_CONTROLLER_OVER_SUMO)})"
        )
    if "controller_growth_200_to_1000" in result:
        growth = result["controller_growth_200_to_1000"]
        lines.append(
            f"  200 -> 1000 vehicles: controller cost x {growth:.2f}"
            f" (target <= {TARGET_SCALING_200_TO_1000:g}: {verdict(growth <= TARGET_SCALING_200_TO_1000)})"
        )
    lines.append(
        "density scenario (1800 veh/h/lane at 30 mph, 10 % AVs, half the rest equipped, one pedestrian"
    )
    lines.append("walking per crossing on average, height-aware sensors):")
    lines.append("  vehicles  walking  road km  read/step  SUMO ms/step  controller ms/step  controller/SUMO")
    for row in result.get("density", []):
        lines.append(
            f"  {row['max_vehicles']:8d}  {row['pedestrians_walking_per_step']:7.1f}"
            f"  {row['road_length_m'] / 1000:7.1f}"
            f"  {row['vehicles_read_per_step']:9.0f}  {row['sumo_ms_per_step']:12.3f}"
            f"  {row['controller_ms_per_step']:18.3f}  {row['controller_over_sumo']:15.2f}"
        )
        if row["vehicles_target"] == 1000:
            ratio = row["controller_over_sumo"]
            ok = ratio <= TARGET_CONTROLLER_OVER_SUMO
            lines.append(
                f"  1000 vehicles, {row['crossings']} crossings: controller/SUMO {ratio:.2f}"
                f" (target <= {TARGET_CONTROLLER_OVER_SUMO:g}: {verdict(ok)})"
            )
    for row in result.get("density", []):
        if "profile_ms_per_step" in row:
            lines.append(
                f"  where a density step goes at {row['max_vehicles']} vehicles (ms/step, one profiled run):"
            )
            lines += [f"    {label:50s} {value:7.2f}" for label, value in row["profile_ms_per_step"].items()]
    sims = [
        (f"crowded road {row['vehicles']} vehicles", row["sim_s_per_wall_s"])
        for row in result["scaling"] if "sim_s_per_wall_s" in row
    ] + [
        (f"density {row['max_vehicles']} vehicles", row["sim_s_per_wall_s"])
        for row in result.get("density", []) if "sim_s_per_wall_s" in row
    ]  # fmt: skip
    if sims:
        lines.append(
            "simulated seconds per wall second (Artery users report 0.05-0.33 at 100 vehicles): "
            + ", ".join(f"{what} {value:.2f}" for what, value in sims)
        )
    for row in result.get("density", []):
        lines.append(
            f"  {row['max_vehicles']:8d} vehicles, thread CPU: SUMO alone"
            f" {row['sumo_cpu_ms_per_step']:.3f} ms,"
            f" co-simulation {row['cosim_cpu_ms_per_step']:.3f} ms, controller/SUMO"
            f" {row['controller_cpu_over_sumo']:.2f}, {row['sim_s_per_cpu_s']:.2f} simulated s per CPU s"
        )
    if result.get("density_scaling_exponent") is not None:
        lines.append(f"  controller CPU ~ vehicles^{result['density_scaling_exponent']:.2f}")
    if "channel" in result:
        channel = result["channel"]
        overhead = channel["its_g5_over_abstract"] - 1.0
        lines.append(
            f"its_g5 against the abstract link, density scene, {channel['max_vehicles']} vehicles"
            f" (CBR {channel['cbr_mean']:.2f}): {channel['abstract_cpu_ms_per_step']:.2f} ->"
            f" {channel['its_g5_cpu_ms_per_step']:.2f} CPU ms/step, {overhead:+.0%}"
            f" (target <= +{TARGET_ITS_G5_OVERHEAD:.0%}: {verdict(overhead <= TARGET_ITS_G5_OVERHEAD)})"
        )
    throughput = result.get("throughput", {})
    for name in ("density_power", "paper"):
        if f"{name}_runs" in throughput:
            lines.append(
                f"study throughput, {name}: {throughput[f'{name}_runs_per_cpu_hour']:.0f} runs per CPU-hour"
                f" ({throughput[f'{name}_cpu_s_per_run']:.2f} CPU s a run"
                f" over {throughput[f'{name}_runs']} runs)"
            )
    wall = result["sweep_paper_wall_s"]
    lines.append(
        f"sweep paper ({result['sweep_paper_runs']} runs, default jobs): {wall:.1f} s wall"
        + (
            f" (target < {TARGET_SWEEP_WALL_S:g} s for 26 runs: {verdict(wall < TARGET_SWEEP_WALL_S)})"
            if result["sweep_paper_runs"] == 26
            else " (quick: not the full sweep)"
        )
    )
    if "targets" in result:
        lines += targets_table(result["targets"])
    return "\n".join(lines)


def to_json(result: dict[str, Any]) -> str:
    """The result as indented JSON."""
    return json.dumps(result, indent=2, sort_keys=True) + "\n"
