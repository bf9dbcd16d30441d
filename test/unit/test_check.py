"""``slip-check`` (the main job's second command, ``./run.sh check``): the thesis's checked numbers."""

from __future__ import annotations

import dataclasses
import json

import pytest

from slip_sim.analysis import thesis_checks
from slip_sim.cli import check

JSON_KEYS = {"case", "quantity", "thesis", "reference", "ours", "tolerance", "relative", "kind", "ok", "note",
             "seconds"}


def test_one_case_table_and_json(capsys: pytest.CaptureFixture[str]) -> None:
    assert check.main(["--only", "actuated-SLIP"]) == 0
    table = capsys.readouterr().out
    cases = thesis_checks.select("actuated-SLIP")
    expected = sum(len(c.checks) for c in cases)
    assert expected >= 5
    assert table.rstrip().endswith(f"{expected} of {expected} checked numbers reproduced")
    assert "v*" in table and "0.970605" in table  # the actuated-SLIP fixed point speed, thesis 0.9706
    assert check.main(["--only", "actuated-SLIP", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert len(rows) == expected and all(set(r) == JSON_KEYS and r["ok"] for r in rows)
    speed = next(r for r in rows if r["quantity"] == "v*")
    assert abs(speed["ours"] - 0.970605) < 1e-5


def test_a_failing_check_is_exit_1_and_says_no(monkeypatch: pytest.MonkeyPatch,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    case = thesis_checks.select("actuated-SLIP")[0]
    wrong = dataclasses.replace(case.checks[0], reference=case.checks[0].reference + 1.0)
    broken = dataclasses.replace(case, checks=(wrong, *case.checks[1:]))
    monkeypatch.setattr(thesis_checks, "CASES", (broken,))
    assert check.main([]) == 1
    table = capsys.readouterr().out
    assert " NO" in table
    assert table.rstrip().endswith(f"{len(case.checks) - 1} of {len(case.checks)} checked numbers reproduced")


def test_the_speed_regulator_row_compares_the_mean_speed_with_v_cmd(capsys: pytest.CaptureFixture[str]) -> None:
    """The row says what it compares: the mean speed minus the configuration's v_cmd (3.70, in the case's
    title), against the thesis's 0 (the speed settles exactly at v_cmd); a v_cmd changed in the file
    moves what it is compared with."""
    from slip_sim.config import load_config

    [case] = thesis_checks.select("all three layers")
    assert "v_cmd 3.70" in case.title
    assert load_config(thesis_checks.config_dir() / case.config).control.commanded_speed == pytest.approx(3.70)
    assert check.main(["--only", "all three layers"]) == 0
    [row] = [line.split() for line in capsys.readouterr().out.splitlines() if line.startswith("  mean speed")]
    assert row[:6] == ["mean", "speed", "-", "v_cmd", "(m/s)", "0"] and abs(float(row[7])) < 1e-9
    report = {"mean_speed": 3.5, "config": str(thesis_checks.config_dir() / case.config)}
    assert thesis_checks.speed_error(report) == pytest.approx(-0.2)


def test_unknown_case_is_one_line_exit_2(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_info:
        check.main(["--only", "no such case"])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "no case title contains" in err


def test_old_name_says_what_replaced_it(capsys: pytest.CaptureFixture[str]) -> None:
    assert check.main_old_name(["--only", "actuated-SLIP"]) == 0
    out = capsys.readouterr()
    assert "now slip-check" in out.err
    assert "checked numbers reproduced" in out.out


@pytest.mark.slow
def test_every_checked_number_is_reproduced(capsys: pytest.CaptureFixture[str]) -> None:
    """The whole table, as ``./run.sh check`` prints it: every check passes, and the summary line counts
    them all (the count test_docs compares with the counts the docs quote)."""
    total = sum(len(c.checks) for c in thesis_checks.CASES)
    assert total >= 60
    status = check.main([])
    table = capsys.readouterr().out
    failed = [line for line in table.splitlines() if line.rstrip().endswith(" NO") or "FAILED:" in line]
    assert status == 0 and not failed, "\n".join(failed)
    assert table.rstrip().endswith(f"{total} of {total} checked numbers reproduced")
