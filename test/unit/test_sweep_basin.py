"""slip-analyze sweep / min-cot / stability / basin / perturb: results against the single-point tools,
process pool and Dask cluster against this process, resuming, the thesis's Fig 2.3 and 3.2 studies,
figures and user mistakes. Grids are small (the machine has 2 cores); the actuated-SLIP runs use the RK4
step 0.005 (its fixed point agrees with step 0.001 to 1e-9)."""

from __future__ import annotations

import csv
import math
import shutil
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from slip_sim.analysis import engines, sweep
from slip_sim.analysis.empirical import NEIGHBOURHOOD
from slip_sim.analysis.return_map import find_fixed_point
from slip_sim.cli.analyze import main
from slip_sim.closed_loop import registry
from slip_sim.config import load_config

STEP = "step=0.005"
EVALUATE_POINT = sweep.evaluate_point
SWEEP = ["sweep", "actuated-slip", "--range", "relative_stiffness=11.5:13:3", "--range", "landing_angle_deg=64:65:3",
         "--set", STEP, "--engine", "accurate", "--quiet"]
BASIN = ["basin", "actuated-slip", "--x", "speed=0.85:1.15:3", "--y", "velocity_angle_rad=0.08:0.24:3", "--set", STEP,
         "--engine", "accurate", "--quiet", "--chunk", "2"]


def rows_of(directory: Path) -> list[dict[str, str]]:
    with (directory / "results.csv").open() as handle:
        return list(csv.DictReader(handle))


def actuated(**overrides: object) -> Any:
    config = load_config(model="actuated-slip", overrides={"step": 0.005, **overrides})
    return config, registry.build(config)


@pytest.fixture(scope="module")
def serial_sweep(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("sweep") / "serial"
    assert main([*SWEEP, "--workers", "1", "--out", str(out)]) == 0
    return out


@pytest.fixture(scope="module")
def serial_basin(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("basin") / "serial"
    assert main([*BASIN, "--workers", "1", "--out", str(out)]) == 0
    return out


@pytest.fixture(scope="module")
def dask_address() -> Iterator[str]:
    distributed = pytest.importorskip("distributed")
    cluster = distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False, host="127.0.0.1",
                                       protocol="tcp://", dashboard_address=None)
    try:
        assert cluster.scheduler_address.startswith("tcp://127.0.0.1:")
        yield cluster.scheduler_address
    finally:
        cluster.close()


def test_sweep_equals_single_point_analysis(serial_sweep: Path) -> None:
    rows = rows_of(serial_sweep)
    assert len(rows) == 9
    for row in rows:
        config, sim = actuated(relative_stiffness=float(row["relative_stiffness"]),
                               landing_angle_deg=float(row["landing_angle_deg"]))
        fp = find_fixed_point(sim.stride, registry.to_internal(sim, config.guess))
        assert row["status"] == "ok", row["reason"]
        assert float(row["fp_speed"]) == pytest.approx(fp.section[0], abs=1e-9)
        assert float(row["fp_velocity_angle_rad"]) == pytest.approx(fp.section[1], abs=1e-9)
        assert float(row["max_abs_eigenvalue"]) == pytest.approx(fp.max_abs_eigenvalue, abs=1e-6)
        assert float(row["contraction"]) == pytest.approx(fp.contraction, abs=1e-6)
        stride = fp.stride
        assert float(row["cost_of_transport"]) == pytest.approx(stride.hip_work / stride.stride_length, abs=1e-9)
        assert float(row["mean_speed"]) == pytest.approx(stride.mean_speed, abs=1e-9)
        assert row["stable"] == ("1" if fp.max_abs_eigenvalue < 1 else "0")


@pytest.mark.slow
def test_pool_and_dask_give_identical_results(serial_sweep: Path, serial_basin: Path, dask_address: str,
                                              tmp_path: Path) -> None:
    expected_sweep = (serial_sweep / "results.csv").read_bytes()
    expected_basin = (serial_basin / "results.csv").read_bytes()
    assert main([*SWEEP, "--workers", "2", "--out", str(tmp_path / "pool")]) == 0
    assert (tmp_path / "pool" / "results.csv").read_bytes() == expected_sweep
    assert main([*SWEEP, "--scheduler", dask_address, "--out", str(tmp_path / "dask")]) == 0
    assert (tmp_path / "dask" / "results.csv").read_bytes() == expected_sweep
    assert main([*BASIN, "--workers", "2", "--out", str(tmp_path / "bpool")]) == 0
    assert (tmp_path / "bpool" / "results.csv").read_bytes() == expected_basin
    assert main([*BASIN, "--scheduler", dask_address, "--out", str(tmp_path / "bdask")]) == 0
    assert (tmp_path / "bdask" / "results.csv").read_bytes() == expected_basin


class Counter:
    """Counts the grid points a sweep computes (in this process: --workers 1); optionally interrupts."""

    def __init__(self, monkeypatch: pytest.MonkeyPatch, interrupt_after: int | None = None) -> None:
        self.calls = 0
        self.interrupt_after = interrupt_after
        original = EVALUATE_POINT

        def counted(task: sweep.PointTask) -> sweep.PointOutcome:
            if self.interrupt_after is not None and self.calls >= self.interrupt_after:
                raise KeyboardInterrupt
            self.calls += 1
            return original(task)

        monkeypatch.setattr(sweep, "evaluate_point", counted)


@pytest.mark.slow
def test_resume_skips_finished_points(serial_sweep: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                      capsys: pytest.CaptureFixture[str]) -> None:
    expected = (serial_sweep / "results.csv").read_bytes()
    out = tmp_path / "study"
    shutil.copytree(serial_sweep, out)
    lines = (out / "results.csv").read_text().splitlines(keepends=True)
    # header + 5 rows kept, and half of a 6th row as a kill mid-write leaves it
    (out / "results.csv").write_text("".join(lines[:6]) + lines[6][:20])
    counter = Counter(monkeypatch)
    assert main([*SWEEP, "--workers", "1", "--out", str(out)]) == 0
    assert counter.calls == 4
    assert (out / "results.csv").read_bytes() == expected
    assert main([*SWEEP, "--workers", "1", "--out", str(out)]) == 0
    assert counter.calls == 4  # nothing left to do
    # a real interruption: 3 points, then Ctrl-C; the rerun does the other 6
    fresh = tmp_path / "interrupted"
    stopper = Counter(monkeypatch, interrupt_after=3)
    assert main([*SWEEP, "--workers", "1", "--out", str(fresh)]) == 130
    assert "rerun the same command to resume" in capsys.readouterr().err
    assert len(rows_of(fresh)) == 3
    again = Counter(monkeypatch)
    assert main([*SWEEP, "--workers", "1", "--out", str(fresh)]) == 0
    assert stopper.calls == 3 and again.calls == 6
    assert (fresh / "results.csv").read_bytes() == expected
    # other arguments in the same directory: a clear one-line error
    with pytest.raises(SystemExit) as exc:
        main([*SWEEP[:3], "relative_stiffness=11:13:3", *SWEEP[4:], "--workers", "1", "--out", str(out)])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "different study" in err[0] and "axes" in err[0]


@pytest.mark.slow
def test_min_cot_fig_2_3(tmp_path: Path) -> None:
    """Fig 2.3 (beta 69 deg, mean speed 1.1): the minimum CoT over stable (tau, zeta) against k_rel has its
    minimum between k_rel 15 and 25, with CoT between 0.09 and 0.2, on the stability edge."""
    out = tmp_path / "fig23"
    code = main(["min-cot", "--range", "relative_stiffness=10:30:5", "--landing-angle", "69", "--mean-speed", "1.1",
                 "--over", "damping_ratio=1.5:0.05:15", "--refine", "7", "--set", STEP, "--engine", "accurate",
                 "--workers", "2", "--quiet", "--out", str(out)])
    assert code == 0
    rows = [r for r in rows_of(out) if r["status"] == "ok"]
    assert len(rows) == 5
    curve = {float(r["relative_stiffness"]): float(r["cost_of_transport"]) for r in rows}
    k_best = min(curve, key=lambda k: curve[k])
    assert 15 <= k_best <= 25
    assert 0.09 <= curve[k_best] <= 0.2
    assert curve[10.0] > curve[k_best] + 0.05 and curve[30.0] > curve[k_best] + 0.05  # V-shaped
    best = next(r for r in rows if float(r["relative_stiffness"]) == k_best)
    assert best["bound"] == "stability_edge"
    assert 0.97 < float(best["max_abs_eigenvalue"]) < 1.0
    # spot check against the single-point analysis at the reported (tau, zeta)
    _, sim = actuated(relative_stiffness=k_best, landing_angle_deg=69.0, hip_torque=float(best["hip_torque"]),
                           damping_ratio=float(best["damping_ratio"]))
    fp = find_fixed_point(sim.stride, np.array([float(best["fp_speed"]), float(best["fp_velocity_angle_rad"])]))
    assert fp.stride.mean_speed == pytest.approx(1.1, abs=1e-8)
    assert fp.stride.hip_work / fp.stride.stride_length == pytest.approx(curve[k_best], abs=1e-9)
    assert (out / "figure.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_stability_fig_3_2(tmp_path: Path) -> None:
    """Fig 3.2 (beta 69 deg, speed 1, CoT 0.13): stable only near k_rel 18.3-19.8, best max|eig| ~0.97."""
    out = tmp_path / "fig32"
    code = main(["stability", "--range", "relative_stiffness=17.5:21:8", "--landing-angle", "69", "--mean-speed", "1",
                 "--cot", "0.13", "--set", STEP, "--engine", "accurate", "--workers", "1", "--quiet",
                 "--out", str(out)])
    assert code == 0
    rows = rows_of(out)
    assert all(r["status"] == "ok" for r in rows)
    stable = [float(r["relative_stiffness"]) for r in rows if r["stable"] == "1"]
    assert stable == [18.5, 19.0, 19.5]
    eig = {float(r["relative_stiffness"]): float(r["max_abs_eigenvalue"]) for r in rows}
    assert min(eig.values()) == pytest.approx(0.97, abs=0.01)
    row = rows[2]
    _, sim = actuated(relative_stiffness=18.5, landing_angle_deg=69.0, hip_torque=float(row["hip_torque"]),
                           damping_ratio=float(row["damping_ratio"]))
    fp = find_fixed_point(sim.stride, np.array([float(row["fp_speed"]), float(row["fp_velocity_angle_rad"])]))
    assert fp.stride.mean_speed == pytest.approx(1.0, abs=1e-8)
    assert fp.stride.hip_work / fp.stride.stride_length == pytest.approx(0.13, abs=1e-8)
    assert fp.max_abs_eigenvalue == pytest.approx(eig[18.5], abs=1e-6)


def direct_return(sim: Any, x: np.ndarray, center: np.ndarray, radius: np.ndarray, max_strides: int) -> int:
    for k in range(1, max_strides + 1):
        result = sim.stride(x)
        if result.fell:
            return -1
        x = result.section
        if np.all(np.abs(x - center) < radius):
            return k
    return 0


def test_basin_equals_direct_stride_loop(serial_basin: Path) -> None:
    config, sim = actuated()
    fp = find_fixed_point(sim.stride, registry.to_internal(sim, config.guess))
    radius = np.array([NEIGHBOURHOOD["speed"], NEIGHBOURHOOD["velocity_angle"]])
    rows = rows_of(serial_basin)
    assert len(rows) == 9
    for row in rows:
        x = np.array([float(row["speed"]), float(row["velocity_angle_rad"])])
        expected = direct_return(sim, x, fp.section, radius, 300)
        assert int(row["returned_at"]) == expected
        assert row["in_basin"] == ("1" if expected > 0 else "0")
    assert {r["in_basin"] for r in rows} == {"0", "1"}  # the slice crosses the basin's edge


def test_basin_resumes(serial_basin: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from slip_sim.analysis import basin

    expected = (serial_basin / "results.csv").read_bytes()
    out = tmp_path / "basin"
    shutil.copytree(serial_basin, out)
    lines = (out / "results.csv").read_text().splitlines(keepends=True)
    (out / "results.csv").write_text("".join(lines[:5]))  # header + 4 of 9 initial conditions
    done: list[int] = []
    original = basin.evaluate_chunk

    def counted(task: basin.BasinTask) -> basin.BasinOutcome:
        done.extend(task.indices)
        return original(task)

    monkeypatch.setattr(basin, "evaluate_chunk", counted)
    assert main([*BASIN, "--workers", "1", "--out", str(out), "--json"]) == 0
    assert sorted(done) == [4, 5, 6, 7, 8]
    assert (out / "results.csv").read_bytes() == expected


def test_basin_any_model_named_components(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "trunk"
    code = main(["basin", "trunk-slip", "--x", "speed=4.7:4.9:2", "--y", "trunk_angle_deg=10:15:2",
                 "--max-strides", "4", "--radius", "speed=1", "--radius", "trunk_angle_deg=5",
                 "--radius", "velocity_angle_deg=5", "--radius", "trunk_rate_deg_s=60", "--engine", "accurate",
                 "--workers", "1", "--quiet", "--out", str(out)])
    assert code == 0
    rows = rows_of(out)
    assert [r["speed_mps"] for r in rows] == ["4.7", "4.9", "4.7", "4.9"]
    assert all(r["in_basin"] == "1" for r in rows)
    assert "basin area" in capsys.readouterr().out


def test_perturb_equals_stride_loop(tmp_path: Path) -> None:
    out = tmp_path / "perturb"
    code = main(["perturb", "actuated-slip", "--delta", "speed=-0.05", "--strides", "8", "--at-stride", "2",
                 "--set", STEP, "--engine", "accurate", "--quiet", "--out", str(out)])
    assert code == 0
    rows = rows_of(out)
    config, sim = actuated()
    fp = find_fixed_point(sim.stride, registry.to_internal(sim, config.guess))
    x = fp.section.copy()
    for k, row in enumerate(rows):
        if k == 2:
            x = x + np.array([-0.05, 0.0])
        assert float(row["speed"]) == pytest.approx(x[0], abs=1e-12)
        assert float(row["velocity_angle_rad"]) == pytest.approx(x[1], abs=1e-12)
        x = sim.stride(x).section
    assert len(rows) == 9 and rows[2]["perturbed"] == "1"


def test_figures_have_labelled_axes(serial_sweep: Path, serial_basin: Path) -> None:
    from slip_sim.analysis.basin import BasinResult, BasinSpec, area_of, assemble, default_radius
    from slip_sim.analysis.grid import Axis
    from slip_sim.figures.studies import basin_figure, perturb_figure, sweep_figure

    config, sim = actuated()
    spec = sweep.SweepSpec(
        command="sweep", model="actuated-slip", config_text="", config_source="", sets=(),
        section_names=sim.section_names, section_in_degrees=sim.section_in_degrees, base_guess=(0.97, 0.16),
        axes=(Axis("relative_stiffness", (11.5, 12.25, 13.0)), Axis("landing_angle_deg", (64.0, 64.5, 65.0))),
        axis_kinds=("key", "key"),
    )
    rows = sweep.typed_rows(rows_of(serial_sweep))
    fig = sweep_figure(spec, config, rows)
    eig_axes = [ax for ax in fig.axes if ax.get_ylabel().startswith("max |eigenvalue|")]
    unit = [line for line in eig_axes[0].get_lines() if str(line.get_label()).startswith("unit stability")]
    assert len(unit) == 1 and np.asarray(unit[0].get_ydata()).tolist() == [1.0, 1.0]
    for ax in fig.axes:
        assert ax.get_xlabel() == "relative_stiffness (dimensionless)"
        assert "(" in ax.get_ylabel() and ax.get_ylabel().endswith(")")
    assert (serial_sweep / "figure.png").read_bytes()[:4] == b"\x89PNG"
    fp = find_fixed_point(sim.stride, registry.to_internal(sim, config.guess))
    bspec = BasinSpec("actuated-slip", "", (), sim.section_names, sim.section_in_degrees,
                      Axis("speed", (0.85, 1.0, 1.15)), Axis("velocity_angle_rad", (0.08, 0.16, 0.24)),
                      tuple(fp.section), default_radius(sim.section_names), 300, "accurate", 2)
    mask, returned = assemble(bspec, rows_of(serial_basin))
    area, fraction, cell = area_of(bspec, mask)
    assert area == pytest.approx(mask.sum() * 0.15 * 0.08) and cell == pytest.approx(0.012)
    bfig = basin_figure(bspec, BasinResult(mask, returned, area, fraction, cell, 9, 0, "test"))
    (ax,) = bfig.axes
    assert ax.get_xlabel() == "speed (dimensionless)" and ax.get_ylabel() == "velocity angle (rad)"
    assert "area" in ax.get_title()
    pfig = perturb_figure("biped", ("speed_mps", "trunk_angle_deg"),
                          [{"stride": 0, "speed_mps": 4.0, "trunk_angle_deg": 9.0}], [4.0, 9.0], [0.05, math.inf], 0)
    assert [a.get_ylabel() for a in pfig.axes] == ["speed (m/s)", "trunk angle (deg)"]
    assert all(a.get_xlabel() == "stride number" for a in pfig.axes)


class FakeFast:
    """Stands in for slip_sim.fast's engine: the accurate map, with a switch to return bad shapes."""

    def __init__(self, sim: Any, broken: bool = False) -> None:
        self.inner = engines.AccurateEngine(sim)
        self.broken = broken

    def stride(self, section: np.ndarray) -> Any:
        return self.inner.stride(section)

    def iterate(self, sections: np.ndarray, max_strides: int, center: Any = None, radius: Any = None) -> Any:
        out = self.inner.iterate(sections, max_strides, center, radius)
        if self.broken:
            out.final = out.final[:, :1]
        return out


def test_fast_engine_adapter_and_auto_fallback(monkeypatch: pytest.MonkeyPatch) -> None:
    config, sim = actuated()
    fp = find_fixed_point(engines.FastAdapter(FakeFast(sim)).stride, registry.to_internal(sim, config.guess))
    assert fp.section[0] == pytest.approx(0.970605, abs=1e-5)
    sections = np.array([fp.section, fp.section + np.array([0.02, 0.0])])
    ok = engines.FastAdapter(FakeFast(sim)).iterate(sections, 50, fp.section, np.array([0.05, 0.035]))
    assert ok.returned_at.tolist() == [1, 1] and ok.fell_at.tolist() == [-1, -1]
    with pytest.raises(engines.EngineError, match="shapes"):
        engines.FastAdapter(FakeFast(sim, broken=True)).iterate(sections, 5, fp.section, np.array([0.05, 0.035]))
    monkeypatch.setitem(sys.modules, "slip_sim.fast", None)  # as if it were not there: import fails
    assert engines.resolve_engine(sim, "auto") == "accurate"
    with pytest.raises(engines.EngineError, match="--engine fast"):
        engines.resolve_engine(sim, "fast")


def test_fast_engine_when_present(tmp_path: Path, serial_basin: Path) -> None:
    """If slip_sim.fast has landed and supports actuated-SLIP: same fixed point and the same basin."""
    config, sim = actuated()
    if engines.resolve_engine(sim, "auto") != "fast":
        pytest.skip("slip_sim.fast is not available for actuated-SLIP")
    engine = engines.make_engine(sim, "fast")
    guess = registry.to_internal(sim, config.guess)
    fast_fp = find_fixed_point(engine.stride, guess)
    accurate_fp = find_fixed_point(sim.stride, guess)
    assert np.allclose(fast_fp.section, accurate_fp.section, atol=1e-9)
    assert fast_fp.max_abs_eigenvalue == pytest.approx(accurate_fp.max_abs_eigenvalue, abs=1e-6)
    out = tmp_path / "fast"
    args = [*BASIN]
    args[args.index("accurate")] = "fast"
    assert main([*args, "--workers", "1", "--out", str(out)]) == 0
    fast_rows, accurate_rows = rows_of(out), rows_of(serial_basin)
    assert [r["returned_at"] for r in fast_rows] == [r["returned_at"] for r in accurate_rows]
    assert {r["engine"] for r in fast_rows} == {"fast (rk8)"}  # the scheme is flagged in every row


def test_default_outputs_go_under_runs_and_say_where(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                     capsys: pytest.CaptureFixture[str]) -> None:
    """Without --out a study writes under runs/ of the working directory (git ignores it) and prints where;
    every default output directory is there (an explicit --out: test_perturb_equals_stride_loop)."""
    from slip_sim.cli.analyze import build_parser

    monkeypatch.chdir(tmp_path)
    assert main(["perturb", "actuated-slip", "--delta", "speed=-0.05", "--strides", "3", "--set", STEP, "--engine",
                 "accurate", "--quiet", "--no-plot"]) == 0
    assert [p.name for p in tmp_path.iterdir()] == ["runs"]
    assert (tmp_path / "runs" / "slip-perturb-actuated-slip" / "results.csv").is_file()
    assert capsys.readouterr().out.splitlines()[-1] == "results in runs/slip-perturb-actuated-slip/results.csv"
    parser = build_parser()
    assert parser.parse_args(["figures", "2.3"]).out == "runs/figures"
    assert parser.parse_args(["robustness", "all"]).out == "runs/robustness"
