"""A user's mistakes on the command line: one line on stderr, exit 2, no traceback, before anything runs. The
commands' ``main`` in this process (what a console script calls); ``integration/test_cli*.py`` run a few of the
same mistakes as real processes, through the entry points."""

from __future__ import annotations

import signal
from collections.abc import Callable, Sequence
from pathlib import Path

import pytest

from slip_sim.cli import analyze, bringup
from slip_sim.config import ConfigError, load_config

from support import ROOT


def run_main(main: Callable[[Sequence[str]], int | None], args: Sequence[str],
             capsys: pytest.CaptureFixture[str]) -> tuple[int, list[str]]:
    """``main(args)`` in this process: its exit code and the lines it wrote to stderr. Bring-up's ``main``
    installs its SIGTERM handler first; the test process's own is restored afterwards."""
    handler = signal.getsignal(signal.SIGTERM)
    try:
        code = main(list(args)) or 0
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else 1
    finally:
        signal.signal(signal.SIGTERM, handler)
    return code, capsys.readouterr().err.strip().splitlines()


def one_line_exit_2(code: int, lines: list[str], fragment: str) -> None:
    assert code == 2, lines
    assert len(lines) == 1, lines
    assert fragment in lines[0], lines


@pytest.mark.parametrize(
    "args, fragment",
    [
        (("fixed-point", "hopper"), "invalid choice"),
        (("fixed-point", "actuated-slip", "--set", "relative_stiffness=-2"), "relative_stiffness"),
        (("fixed-point", "actuated-slip", "--set", "nonsense"), "NAME=VALUE"),
        (("fixed-point", "actuated-slip", "--guess", "speeed=1"), "speeed"),
        (("fixed-point", "actuated-slip", "--config", "/no/such.yaml"), "no such file"),
        (("fixed-point", "actuated-slip", "--config", "config/trunk_slip_case_d.yaml"), "trunk-slip"),
        (("frobnicate",), "invalid choice"),
    ],
)
def test_analyze_mistakes(args: tuple[str, ...], fragment: str, capsys: pytest.CaptureFixture[str],
                          monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(ROOT)  # the relative config paths, as a user in the checkout types them
    one_line_exit_2(*run_main(analyze.main, args, capsys), fragment)


@pytest.mark.parametrize(
    "args, fragment",
    [
        (("sweep", "actuated-slip", "--range", "stiffnes=10:30:5"), "unknown actuated-slip numeric key"),
        (("sweep", "actuated-slip", "--range", "relative_stiffness=10:30"), "START:STOP:N"),
        (("sweep", "actuated-slip", "--range", "relative_stiffness=10:30:x"), "must be an integer"),
        (("sweep", "actuated-slip", "--range", "relative_stiffness=10:30:3", "--free", "hip_torque"),
         "as many --target"),
        (("sweep", "actuated-slip", "--range", "relative_stiffness=-5:30:3"), "relative_stiffness=-5"),
        (("basin", "trunk-slip", "--x", "spead=3.5:5.5:10", "--y", "trunk_angle_deg=-20:40:10"),
         "unknown section component"),
        (("perturb", "biped", "--delta", "speed"), "NAME=VALUE"),
    ],
)
def test_study_mistakes(args: tuple[str, ...], fragment: str, tmp_path: Path,
                        capsys: pytest.CaptureFixture[str]) -> None:
    code, lines = run_main(analyze.main, [*args, "--out", str(tmp_path / "out"), "--engine", "accurate"], capsys)
    one_line_exit_2(code, lines, fragment)
    assert not (tmp_path / "out").exists()  # refused before any study started


@pytest.mark.parametrize(("terrain", "fragment"), [
    ("{positions: [2.0, 1.0], heights: [0.1, 0.0]}", "positions[1]=1 is not after positions[0]=2"),
    ("{positions: [1.0], heights: [.nan]}", "heights[0]=nan: not a finite number"),
    ("{positions: [1.0], heights: [0.95]}", "heights[0]=0.95: a step of 0.95 is not smaller than the leg length 0.9"),
    ("{positions: [1.0, 2.0], heights: [0.1]}", "1 heights for 2 positions"),
    ("{bumps: [1]}", "unknown key 'bumps'"),
    ("{slope_deg: 60}", "slope_deg=60 is outside"),
])
def test_bad_terrain_is_one_line_naming_the_key(tmp_path: Path, terrain: str, fragment: str,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    text = (ROOT / "config" / "biped.yaml").read_text() + f"\nterrain: {terrain}\n"
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError) as caught:
        load_config(path)
    assert fragment in str(caught.value) and "[terrain]" in str(caught.value)
    one_line_exit_2(*run_main(analyze.main, ["fixed-point", "biped", "--config", str(path)], capsys), fragment)


@pytest.mark.parametrize(
    "args, fragment",
    [
        (("--strides", "0"), "--strides"),
        (("--perturb-every", "0"), "--perturb-every"),
        (("--layers", "real_time,warp"), "warp"),
        (("--period", "5"), "--period"),
        (("/no/such.yaml",), "no such file"),
        (("--layer", "kalman:x"), "ROLE must be one of"),
        (("--layer", "real_time:slip_real_time"), "already started"),
        (("--layer", "real_time:x:/no/such.params.yaml"), "parameter file"),
        (("--switch-at", "5:slip_real_time_stiff,slip_real_time"), "not started by this run"),
        (("--switch-at", "five:slip_real_time"), "STRIDE:ACTIVATE"),
        (("--domain-id", "400"), "--domain-id"),
        (("config/biped_hardware.yaml", "--compose"), "--compose: with interface: hardware"),
        (("--chain", "estimator,real_time"), "chaining is the controller manager's"),
        (("config/biped_hardware.yaml", "--chain", "estimator,real_time", "--layers", "real_time,event"),
         "needs the estimator and real_time layers"),
        (("config/biped_hardware.yaml", "--chain", "estimator,real_time", "--on-exit", "real_time=ignore"),
         "are the controller manager's"),
        (("config/biped_hardware.yaml", "--chain", "estimator,real_time", "--layer", "real_time:fast"),
         "outside the chain"),
        (("--compose", "--on-exit", "real_time=ignore"), "--compose: one process"),
        (("--background-nice", "25"), "--background-nice 25: a niceness in [0, 19]"),
        (("config/biped_hardware.yaml", "--compose", "--chain", "estimator,real_time", "--plant", "external"),
         "--compose: the container composes slip-sim"),
        (("--perturb-ground", "nan"), "--perturb-ground must be a finite number"),
        (("--perturb-ground", "-0.95"), "smaller than the leg length 0.9"),
    ],
)
def test_bringup_mistakes(args: tuple[str, ...], fragment: str, capsys: pytest.CaptureFixture[str],
                          monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(ROOT)
    code, lines = run_main(bringup.main, args, capsys)
    assert code == 2, lines
    assert lines and fragment in lines[-1], lines  # argparse's own errors come after its usage lines
