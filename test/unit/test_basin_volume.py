"""Monte-Carlo basin volumes (slip-analyze basin-volume), the RK8 engine's verdicts, the volume objective."""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from slip_sim.analysis import basin_cuts
from slip_sim.analysis import basin_volume as bv
from slip_sim.analysis.basin import BasinSpec, BasinTask
from slip_sim.analysis.basin import evaluate_chunk as evaluate_slice
from slip_sim.analysis.engine_agreement import compare
from slip_sim.analysis.engines import exact_engine, make_engine, resolve_engine
from slip_sim.analysis.grid import Axis
from slip_sim.analysis.studies import ModelRequest, Prepared
from slip_sim.analysis.tick_loops import TickLoopEngine
from slip_sim.cli.analyze import main
from slip_sim.closed_loop import registry
from slip_sim.closed_loop.offline import run_layered
from slip_sim.config import ConfigError, config_dir, load_config
from slip_sim.runtime.sensors import BipedSensorParameters

LAYERED = ("biped.yaml", "biped_speed_feedback.yaml", "biped_transition.yaml", "biped_speed_regulator.yaml",
           "trunk_slip_case_c.yaml", "trunk_slip_case_d.yaml", "trunk_slip_case_combined.yaml")


def spec_of(name: str, samples: int, max_strides: int = 300, **kw: object) -> bv.VolumeSpec:
    path = str(config_dir() / name)
    model = load_config(path).model
    prep = Prepared(ModelRequest(model, path, engine=str(kw.pop("engine", "rk8"))))
    request = bv.VolumeRequest(ModelRequest(model, path), samples=samples, max_strides=max_strides,
                               **kw)  # type: ignore[arg-type]
    return bv.build_spec(request, prep, prep.fixed_point().section)


def test_wilson_interval_known_values() -> None:
    # Wilson (1927) / Agresti & Coull (1998): 0 of 10 -> (0, 0.2775), 5 of 10 -> (0.2366, 0.7634)
    low, high = bv.wilson(0, 10)
    assert low == 0.0 and high == pytest.approx(0.27753, abs=1e-4)
    low, high = bv.wilson(5, 10)
    assert (low, high) == (pytest.approx(0.23659, abs=1e-4), pytest.approx(0.76341, abs=1e-4))
    low, high = bv.wilson(300, 1000)
    assert low < 0.3 < high and high - low == pytest.approx(2 * 1.96 * math.sqrt(0.21 / 1000), rel=0.02)


@pytest.mark.parametrize("sampler", bv.SAMPLERS)
def test_samples_do_not_depend_on_the_split(sampler: str) -> None:
    whole = bv.unit_samples(sampler, 7, 5, 0, 40)
    parts = np.vstack([bv.unit_samples(sampler, 7, 5, 0, 13), bv.unit_samples(sampler, 7, 5, 13, 27)])
    assert np.array_equal(whole, parts)
    assert whole.min() >= 0.0 and whole.max() < 1.0
    assert not np.array_equal(whole, bv.unit_samples(sampler, 8, 5, 0, 40))  # the seed matters


def test_box_units_volume_and_held_memory() -> None:
    spec = spec_of("biped_speed_regulator.yaml", 16)
    held = [n for n, h in zip(spec.section_names, spec.half_widths, strict=True) if h is None]
    assert held == ["landing_angle_deg", "speed_integral_mps"]  # the layers' memory is held
    assert spec.box_unit() == "m/s x deg^4 x (deg/s)^2"
    assert spec.box_volume() == pytest.approx(3.0 * 24 * 20 * 20 * 400 * 80 * 800)
    user = spec.user_samples(0, 16)
    center = spec.center_user()
    for i, h in enumerate(spec.half_widths):
        if h is None:
            assert np.all(user[:, i] == center[i])
        else:
            assert np.all(np.abs(user[:, i] - center[i]) <= h)


@pytest.mark.parametrize("items, fragment", [
    (("speed=0",), "--half-width speed_mps=0: must be > 0"),
    (("trunk_angle_deg=-3",), "--half-width trunk_angle_deg=-3: must be > 0"),
    (("speed=5",), "speed_mps = -0.98"),
    (("left_leg_angle_deg=75",), "left_leg_angle_deg = 186.8"),
    (("bogus=1",), "unknown section component"),
])
def test_bad_boxes_name_the_coordinate(items: tuple[str, ...], fragment: str) -> None:
    with pytest.raises(ConfigError, match=None) as info:
        spec_of("biped.yaml", 16, half_widths=items)
    assert fragment in str(info.value)
    assert "\n" not in str(info.value)


def test_cli_bad_input_is_one_line_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    for config, extra in (("biped.yaml", ["--half-width", "speed=0"]),
                          ("biped.yaml", ["--half-width", "right_leg_angle_deg=90"]),
                          ("biped.yaml", ["--samples", "0"]),
                          ("biped.yaml", ["--loop", "sensed"]),  # no sensors section
                          ("biped.yaml", ["--sensors-from", "biped_sensed.yaml"]),  # without --loop sensed
                          ("trunk_slip_case_d.yaml", ["--loop", "ticks"])):  # the tick loops are the biped's
        with pytest.raises(SystemExit) as info:
            main(["basin-volume", config, "--samples", "16", "--out", str(tmp_path), *extra])
        assert info.value.code == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("slip-analyze: error: --") and "Traceback" not in err[0]


def tick_verdicts(spec: bv.VolumeSpec, loop: str, rows: np.ndarray, max_strides: int) -> list[tuple[int, int]]:
    engine = TickLoopEngine(load_config(spec.config_name), loop, sensors=BipedSensorParameters(),
                            estimator=load_config(str(config_dir() / "biped_sensed.yaml")).estimator)
    result = engine.iterate(rows, max_strides, np.array(spec.center), np.array(spec.radius))
    return list(zip(result.returned_at.tolist(), result.fell_at.tolist(), strict=True))


def test_tick_loops_agree_with_the_stride_map_on_verdicts() -> None:
    """The fixed point returns at once, a 1.2 m/s speed drop falls, a pushed trunk returns: the 1 kHz loop
    from the truth and from ideal sensors give the stride map's verdicts, the return within a stride or two
    of the map's (torques held per tick, the events on the tick grid)."""
    spec = spec_of("biped_transition.yaml", 4, 20)
    rows = np.tile(np.array(spec.center), (3, 1))
    rows[1, 0] -= 1.2
    rows[2, 5] += math.radians(8.0)
    model = make_engine(registry.build(load_config(spec.config_name)), "rk8").iterate(
        rows, 20, np.array(spec.center), np.array(spec.radius))
    assert model.returned_at[0] == 1 and model.fell_at[1] > 0 and model.returned_at[2] > 1
    for loop in ("ticks", "sensed"):
        verdicts = tick_verdicts(spec, loop, rows, 20)
        assert verdicts[0] == (1, -1), loop
        assert verdicts[1][0] == -1 and abs(verdicts[1][1] - model.fell_at[1]) <= 1, loop
        assert verdicts[2][1] == -1 and abs(verdicts[2][0] - model.returned_at[2]) <= 2, loop


def test_until_ends_a_tick_run_at_its_event() -> None:
    config = load_config(str(config_dir() / "biped.yaml"))
    sim = registry.build(config)
    section = registry.to_internal(sim, config.guess)
    result = run_layered(sim, config.control.controller(), section, 1e-3, 10,
                         until=lambda event: event.kind == "stride" and event.stride_index == 1)
    assert len(result.strides) == 2 and not result.fallen


@pytest.mark.slow
def test_the_sensed_loop_returns_to_its_own_orbit() -> None:
    """From the nominal sensors the loop settles 2-3 neighbourhood radii faster than the model's fixed
    point (the sensors' biases), so the sensed study's neighbourhood is centred on its own orbit."""
    spec = spec_of("biped_speed_feedback.yaml", 8, 30, loop="sensed",
                   sensors_from=str(config_dir() / "biped_sensed.yaml"))
    assert spec.target is not None and spec.study()["loop"] == "sensed"
    offset = (np.array(spec.target) - np.array(spec.center)) / np.array(spec.radius)
    assert 1.5 < offset[0] < 4.0  # speed, in neighbourhood radii
    result = bv.measure(spec)
    assert result.counts["returned"] >= 1 and sum(result.counts.values()) == 8
    assert result.spec.engine_label.startswith("sensed loop (1000 Hz")


def test_outside_samples_are_counted_not_dropped() -> None:
    spec = spec_of("biped.yaml", 128, 30, half_widths=("speed=5",), outside="count")
    result = bv.measure(spec)
    user = spec.user_samples(0, 128)
    outside = int(np.sum(user[:, 0] <= 0.0))
    assert outside > 0 and result.counts["outside"] == outside
    assert sum(result.counts.values()) == 128  # every sample has a verdict
    assert result.estimate.n == 128  # outside samples stay in the denominator


@pytest.fixture(scope="module")
def study(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Path]:
    out = tmp_path_factory.mktemp("volume")
    assert main(["basin-volume", "biped.yaml", "trunk_slip_case_d.yaml", "--samples", "96", "--chunk", "32",
                 "--workers", "1", "--out", str(out), "--quiet"]) == 0
    yield out


def test_study_outputs_and_numbers(study: Path) -> None:
    summary = json.loads((study / "summary.json").read_text())
    for name in ("biped", "trunk_slip_case_d"):
        s = summary[name]["summary"]
        assert s["samples"] == 96 and s["returned"] + s["fell"] + s["neither"] + s["outside"] == 96
        assert s["fraction"] == s["returned"] / 96
        assert s["fraction_95"][0] < s["fraction"] < s["fraction_95"][1]
        assert s["volume"] == pytest.approx(s["fraction"] * s["box_volume"])
        assert s["engine"] == "fast (rk8)"
        rows = list(csv.DictReader((study / name / "results.csv").open()))
        assert [int(r["index"]) for r in rows] == list(range(96))
        assert sum(r["status"] == "returned" for r in rows) == s["returned"]
        times = summary[name]["return_times"]
        assert sum(times.values()) == s["returned"]
        assert all(1 <= int(k) <= 300 for k in times)
        conv = summary[name]["convergence"]
        assert [c["n"] for c in conv] == [16, 32, 64, 96]
        assert s["not_fallen_fraction"] == (s["returned"] + s["neither"]) / 96
        cuts = json.loads((study / name / "cuts.json").read_text())
        assert list(cuts) == ["speed_mps,velocity_angle_deg", "trunk_angle_deg,trunk_rate_deg_s"]
        assert all(c["projection_share"] == s["fraction"] and c["cut_points"] == 1600 for c in cuts.values())
        assert (study / name / "cuts.png").stat().st_size > 10_000
    assert (study / "figure.png").stat().st_size > 10_000
    assert "| `biped` | 96 |" in (study / "summary.md").read_text()
    assert (study / "summary.csv").read_text().count("\n") == 3


def test_rows_equal_a_direct_iterate(study: Path) -> None:
    spec = spec_of("trunk_slip_case_d.yaml", 96)
    _, sim, _ = spec.factory().build({})
    engine = make_engine(sim, "rk8")
    x = spec.to_internal(spec.user_samples(0, 96))
    direct = engine.iterate(x, 300, np.array(spec.center), np.array(spec.radius))
    rows = list(csv.DictReader((study / "trunk_slip_case_d" / "results.csv").open()))
    assert [int(r["returned_at"]) for r in rows] == direct.returned_at.tolist()


def test_larger_n_resumes_and_reuses(study: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    out = tmp_path / "copy"
    import shutil

    shutil.copytree(study / "biped", out / "biped")
    calls: list[int] = []
    original = bv.evaluate_chunk

    def counted(task: bv.VolumeTask) -> bv.VolumeChunk:
        calls.append(len(task.indices))
        return original(task)

    monkeypatch.setattr(bv, "evaluate_chunk", counted)
    assert main(["basin-volume", "biped.yaml", "--samples", "128", "--chunk", "32", "--workers", "1",
                 "--out", str(out), "--quiet", "--no-plot"]) == 0
    assert sum(calls) == 32  # only the new samples
    fresh = bv.measure(spec_of("biped.yaml", 128))
    s = json.loads((out / "summary.json").read_text())["biped"]["summary"]
    assert s["returned"] == fresh.counts["returned"] and s["reused"] == 96


def test_dask_gives_the_same_rows(study: Path, tmp_path: Path) -> None:
    distributed = pytest.importorskip("distributed")
    cluster = distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False, host="127.0.0.1",
                                       protocol="tcp://", dashboard_address=None)
    try:
        assert main(["basin-volume", "trunk_slip_case_d.yaml", "--samples", "96", "--chunk", "32", "--scheduler",
                     cluster.scheduler_address, "--out", str(tmp_path), "--quiet", "--no-plot"]) == 0
    finally:
        cluster.close()
    assert ((tmp_path / "trunk_slip_case_d" / "results.csv").read_text()
            == (study / "trunk_slip_case_d" / "results.csv").read_text())


def test_rk8_engine_choice() -> None:
    config = load_config(config_dir() / "biped.yaml")
    sim = registry.build(config)
    assert resolve_engine(sim, "rk8") == "rk8"
    assert make_engine(sim, "rk8").label == "fast (rk8)"
    assert make_engine(sim, "fast").label == "fast (replica)"
    x = registry.to_internal(sim, config.guess)
    a, b = make_engine(sim, "rk8").stride(x), exact_engine(sim).stride(x)
    assert np.max(np.abs(a.section - b.section)) < 1e-6  # the same map, another scheme


@pytest.mark.parametrize("name", LAYERED)
def test_rk8_verdicts_agree_with_the_replica_small(name: str) -> None:
    agreement = compare(spec_of(name, 128))
    assert agreement.share >= 0.995, agreement.disagreements
    assert agreement.near_boundary == len(agreement.disagreements)


@pytest.mark.slow
@pytest.mark.study  # study-sized (~9 min of CPU for the six): ./test.sh -m study; the suite runs the 128-sample check
@pytest.mark.parametrize("name", LAYERED)
def test_rk8_verdicts_agree_with_the_replica_10k(name: str) -> None:
    """>= 99.5 % of 10^4 samples agree; every disagreement within the radius of a boundary."""
    agreement = compare(spec_of(name, 10_000))
    assert agreement.share >= 0.995, agreement.share
    assert agreement.near_boundary == len(agreement.disagreements), agreement.disagreements


@pytest.mark.slow
def test_tuner_basin_volume_objectives() -> None:
    from slip_sim.analysis.tune import Bound, Tuner

    path = config_dir() / "biped_speed_feedback.yaml"
    bounds = [Bound("flight_speed_gain", 0.0, 6.0)]
    volume = Tuner(path, bounds, "basin-volume", volume_samples=64)
    evaluation = volume.evaluate({"flight_speed_gain": 3.0})
    assert evaluation.fixed_point is not None
    spec = bv.volume_spec(path, "biped", evaluation.values, evaluation.fixed_point.section, samples=64,
                          max_strides=300)
    share = bv.measure(spec).estimate.fraction
    assert evaluation.objective == -share and 0.0 < share < 1.0
    volume.objective, volume.weight, volume._evaluated = "basin-volume+max-eig", 0.25, {}  # the same base orbit
    both = volume.evaluate({"flight_speed_gain": 3.0})
    assert both.objective == pytest.approx(0.25 * evaluation.fixed_point.max_abs_eigenvalue - 0.75 * share)


def test_a_cut_is_the_basin_commands_slice_of_the_same_box() -> None:
    """The cut's verdicts equal the ``basin`` command's on the same grid, engine, cap and neighbourhood."""
    spec = spec_of("trunk_slip_case_d.yaml", 64, 60)
    view = basin_cuts.cut(spec, "speed_mps", "trunk_angle_deg", points=6)
    slice_spec = BasinSpec(spec.model, spec.config_text, spec.sets, spec.section_names, spec.section_in_degrees,
                           Axis("speed_mps", tuple(view.x)), Axis("trunk_angle_deg", tuple(view.y)), spec.center,
                           spec.radius, spec.max_strides, spec.engine, 64)
    rows = evaluate_slice(BasinTask(slice_spec, tuple(range(slice_spec.size)))).rows
    expected = np.zeros((6, 6))
    for row in rows:
        expected[int(row["iy"]), int(row["ix"])] = float(bool(row["in_basin"]))
    assert np.array_equal(view.returned, expected)
    assert 0.0 < view.share < 1.0 and view.center == (spec.center_user()[0], spec.center_user()[2])


def test_a_projection_counts_every_sample_once() -> None:
    spec = spec_of("trunk_slip_case_d.yaml", 200, 60)
    rows = [{k: str(v) for k, v in r.items()} for r in bv.evaluate_chunk(bv.VolumeTask(spec, tuple(range(200)))).rows]
    view = basin_cuts.projection(spec, rows, "speed_mps", "velocity_angle_deg", bins=4)
    returned = sum(r["status"] == "returned" for r in rows)
    assert view.samples == 200 and view.share == pytest.approx(returned / 200)
    assert np.nanmin(view.returned) >= 0.0 and np.nanmax(view.returned) <= 1.0


@pytest.mark.parametrize("items, fragment", [
    (("speed",), "give two section components"),
    (("speed,landing_angle",), "held at the fixed point"),
    (("speed,nope",), "unknown section component"),
])
def test_bad_cuts_are_one_line(items: tuple[str, ...], fragment: str) -> None:
    names = registry.build(load_config(str(config_dir() / "biped_transition.yaml"))).section_names
    with pytest.raises(ConfigError) as info:
        basin_cuts.parse_cuts(names, bv.parse_half_widths(names, ()), items)
    assert fragment in str(info.value) and "\n" not in str(info.value)
