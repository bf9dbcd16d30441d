"""slip-analyze figures (old name: reproduce): every supported thesis figure is produced (PNG, CSV, index),
its axes are labelled, and its CSV values equal single-point runs of the tools; every study is the
command line it names; unknown figures are a one-line error. Quick grids (the machine has 2 cores)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from matplotlib.figure import Figure

from slip_sim.analysis.thesis_figures import RECIPES, load, read_rows, resolve
from slip_sim.cli.analyze import basin_request, build_parser, main, perturb_request, sweep_request
from slip_sim.figures.thesis import DRAWERS


@pytest.fixture(scope="module")
def quick(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """One quick run of figures from each chapter (shared studies included: 3.6-3.8 share data)."""
    out = tmp_path_factory.mktemp("reproduce")
    assert main(["figures", "2.3", "3.2", "3.8", "4.9", "5.6", "5.7", "--quick", "--out", str(out),
                 "--workers", "1"]) == 0
    return out


@pytest.mark.slow
def test_every_figure_is_written_with_csv_and_index(quick: Path) -> None:
    for figure in ("2_3", "3_2", "3_8", "4_9", "5_6", "5_7"):
        png, csv = quick / f"fig_{figure}.png", quick / f"fig_{figure}.csv"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20_000
        assert len(read_rows(csv)) > 5
    index = (quick / "index.md").read_text()
    for figure in ("2.3", "3.2", "3.8", "4.9", "5.6", "5.7"):
        assert f"## Fig {figure} " in index
        assert f"(fig_{figure.replace('.', '_')}.png)" in index
    assert "FAILED" not in index


@pytest.mark.slow
def test_studies_side_by_side_give_the_rows_of_studies_one_after_another(
        quick: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """With two workers a figure's sweeps run side by side, one study per process: Figs 3.2 and 2.3 are
    then byte for byte what the one-process run (the fixture) wrote."""
    capsys.readouterr()
    assert main(["figures", "3.2", "2.3", "--quick", "--out", str(tmp_path), "--workers", "2"]) == 0
    assert "Fig 3.2: 2 studies on a local pool of 2 processes" in capsys.readouterr().err
    for stem in ("fig_3_2", "fig_2_3"):
        assert (tmp_path / f"{stem}.csv").read_bytes() == (quick / f"{stem}.csv").read_bytes()


@pytest.mark.parametrize("figure", ["2.3", "3.2", "3.8", "4.9", "5.6", "5.7"])
@pytest.mark.slow
def test_every_panel_is_labelled(quick: Path, figure: str) -> None:
    recipe = RECIPES[figure]
    data = load(recipe.studies(True), quick / "studies-quick")
    fig = Figure()
    DRAWERS[figure](data, fig)
    assert fig.axes
    for ax in fig.axes:
        assert ax.get_xlabel() and (ax.get_ylabel() or ax.get_title()), (figure, ax.get_title())


@pytest.mark.slow
def test_stability_csv_equals_a_single_fixed_point(quick: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """A Fig 3.2 row (tau and zeta solved for speed 1, CoT 0.13): the fixed point of those parameters alone
    has the same max |eig| (fast engine in the study, accurate engine here: 1e-6)."""
    rows = [r for r in read_rows(quick / "fig_3_2.csv") if r["status"] == "ok"]
    row = min(rows, key=lambda r: abs(r["relative_stiffness"] - 20))
    capsys.readouterr()
    assert main(["fixed-point", "actuated-slip", "--set", f"relative_stiffness={row['relative_stiffness']!r}",
                 "--set", "landing_angle_deg=69", "--set", f"hip_torque={row['hip_torque']!r}",
                 "--set", f"damping_ratio={row['damping_ratio']!r}",
                 "--guess", f"speed={row['fp_speed']!r}",
                 "--guess", f"velocity_angle_rad={row['fp_velocity_angle_rad']!r}",
                 "--json", "--quiet"]) == 0
    single = json.loads(capsys.readouterr().out)
    assert single["max_abs_eigenvalue"] == pytest.approx(row["max_abs_eigenvalue"], abs=1e-6)
    assert single["mean_speed"] == pytest.approx(1.0, abs=1e-7)
    assert single["cost_of_transport"] == pytest.approx(0.13, abs=1e-7)


@pytest.mark.slow
def test_basin_csv_equals_iterating_one_initial_condition(quick: Path) -> None:
    """A Fig 5.7 basin cell: iterating that initial condition with the accurate stride map gives the same
    in-basin / fell outcome."""
    from slip_sim.analysis.engines import AccurateEngine
    from slip_sim.analysis.return_map import find_fixed_point
    from slip_sim.closed_loop import registry
    from slip_sim.config import config_dir, load_config

    rows = read_rows(quick / "studies-quick" / "basin-biped_speed_feedback-v-delta" / "results.csv")
    report = json.loads((quick / "studies-quick" / "basin-biped_speed_feedback-v-delta" / "results.json").read_text())
    config = load_config(config_dir() / "biped_speed_feedback.yaml")
    sim = registry.build(config)
    fp = find_fixed_point(sim.stride, registry.to_internal(sim, config.guess))
    center = np.array(fp.section)
    radius = np.array([v if v is not None else np.inf for v in report["summary"]["radius"].values()])
    radius = np.array([registry.to_internal(sim, dict(zip(sim.section_names, radius, strict=True)))]).ravel()
    radius[~np.isfinite(radius)] = np.inf
    picked = [next(r for r in rows if r["in_basin"] == 1), next(r for r in rows if r["fell_at"] >= 0)]
    engine = AccurateEngine(sim)
    for row in picked:
        user = registry.to_user(sim, center)
        user["speed_mps"], user["velocity_angle_deg"] = row["speed_mps"], row["velocity_angle_deg"]
        result = engine.iterate(np.array([registry.to_internal(sim, user)]), 300, center, radius)
        assert int(result.returned_at[0]) == row["returned_at"]
        assert int(result.fell_at[0]) == row["fell_at"]


@pytest.mark.slow
def test_cot_minimum_of_fig_2_3_is_the_human_region(quick: Path) -> None:
    """Quick grid of Fig 2.3: the minimum lies at k_rel 15-25 with CoT 0.09-0.2 (docs/conventions.md: ~20, ~0.115)."""
    rows = [r for r in read_rows(quick / "fig_2_3.csv") if r["status"] == "ok" and np.isfinite(r["objective"])]
    best = min(rows, key=lambda r: r["objective"])
    assert 15 <= best["relative_stiffness"] <= 25
    assert 0.09 <= best["objective"] <= 0.2


def test_every_recipe_lists_its_studies() -> None:
    """All 23 figures: studies with unique keys per figure, valid slip-analyze commands, quick smaller."""
    assert len(RECIPES) == 23
    for recipe in RECIPES.values():
        full, fast = recipe.studies(False), recipe.studies(True)
        assert full and fast
        assert len({s.key for s in full}) == len(full)
        assert all(s.argv[0] in ("min-cot", "stability", "sweep", "basin", "perturb") for s in full)
    assert [r.figure for r in resolve(["fig2.3", "5.14", "2.3"])] == ["2.3", "5.14"]
    assert len(resolve(["all"])) == 23


def test_every_study_is_the_command_line_it_names() -> None:
    """Each study's request is what `slip-analyze` makes of the command line it reports (so a failing study's
    message can be rerun by hand, and the recipes use the CLI's defaults)."""
    parser = build_parser()
    to_request = {"min-cot": sweep_request, "stability": sweep_request, "sweep": sweep_request,
                  "basin": basin_request, "perturb": perturb_request}
    for figure in ("2.3", "3.2", "4.6", "4.9", "5.6", "5.14"):
        for study in RECIPES[figure].studies(True):
            args = parser.parse_args(list(study.argv))
            assert to_request[study.command](args) == study.request, (figure, study.key)


@pytest.mark.slow
def test_fig_2_3_reports_its_grid_step(quick: Path) -> None:
    """The quick grid of Fig 2.3 is k_rel 5:40:8, so its finding names step 5 (the full grid: step 1)."""
    finding = RECIPES["2.3"].finding(load(RECIPES["2.3"].studies(True), quick / "studies-quick"))
    assert finding.endswith("(grid step 5)"), finding
    index = (quick / "index.md").read_text()
    assert "(grid step 5)" in index


def test_list_names_every_figure(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["figures", "--list"]) == 0
    out = capsys.readouterr().out
    assert all(f in out for f in RECIPES)


def test_reproduce_is_the_old_name_of_figures(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["reproduce", "--list"]) == 0
    captured = capsys.readouterr()
    assert all(f in captured.out for f in RECIPES)
    assert captured.err.strip().splitlines() == [captured.err.strip()] and "now 'figures'" in captured.err
