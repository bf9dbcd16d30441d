"""The documentation: README.md and docs/*.md link only to files (and headings) that exist, the README stays
short, the check-table counts they quote are what ``slip-check`` prints, and nothing points outside the
repository."""

from __future__ import annotations

import re
from collections.abc import Iterator
from functools import cache
from pathlib import Path
from urllib.parse import unquote

import pytest

from support import ROOT, readme_bringup_sample, run_independent

README = ROOT / "README.md"
DOCS = sorted((ROOT / "docs").glob("*.md"))
PAGES = [README, *DOCS]
README_MAX_LINES = 200
#: Files whose check-table counts ("62 of 62 checked numbers") must match slip-check.
COUNT_PAGES = [README, ROOT / "docs" / "thesis-results.md"]
COUNT = re.compile(r"(\d+) of (\d+) checked numbers")

FENCE = re.compile(r"^(```|~~~).*?^\1[ \t]*$", re.MULTILINE | re.DOTALL)
INLINE_CODE = re.compile(r"`[^`\n]*`")
#: [text](target) and ![alt](target), with an optional "title"; reference-style links are not used.
LINK = re.compile(r"!?\[(?:[^\]\[]|\[[^\]]*\])*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
HTML_REF = re.compile(r"<(?:img|a)\b[^>]*?\b(?:src|href)=\"([^\"]+)\"", re.IGNORECASE)
HEADING = re.compile(r"^ {0,3}(#{1,6})[ \t]+(.+?)[ \t#]*$", re.MULTILINE)
EXTERNAL = re.compile(r"^[a-z][a-z0-9+.-]*:", re.IGNORECASE)  # http:, https:, mailto:, ...


def prose(text: str) -> str:
    """The text without fenced code blocks and inline code (links there are not links)."""
    return INLINE_CODE.sub("", FENCE.sub("", text))


def links(page: Path) -> Iterator[str]:
    text = prose(page.read_text(encoding="utf-8"))
    for pattern in (LINK, HTML_REF):
        for match in pattern.finditer(text):
            yield match.group(1)


def slug(heading: str) -> str:
    """GitHub's anchor for a heading: markup dropped, lower case, punctuation removed, spaces -> hyphens."""
    text = re.sub(r"!?\[([^\]]*)\]\([^)]*\)", r"\1", heading)  # a link in a heading keeps its text
    text = re.sub(r"<[^>]+>", "", text).strip().lower()
    text = re.sub(r"[^\w\- ]", "", text)
    return text.replace(" ", "-")


@cache
def anchors(page: Path) -> frozenset[str]:
    """Every heading anchor of a markdown file, duplicates numbered as GitHub does (-1, -2, ...)."""
    seen: dict[str, int] = {}
    result: set[str] = set()
    text = FENCE.sub("", page.read_text(encoding="utf-8"))
    for match in HEADING.finditer(text):
        base = slug(match.group(2))
        count = seen.get(base, 0)
        seen[base] = count + 1
        result.add(base if count == 0 else f"{base}-{count}")
    return frozenset(result)


def broken_links(page: Path) -> list[str]:
    problems = []
    for target in links(page):
        if EXTERNAL.match(target):
            continue
        path_part, _, anchor = target.partition("#")
        resolved = (page.parent / unquote(path_part)).resolve() if path_part else page
        if not resolved.exists():
            problems.append(f"{target}: no file {resolved}")
            continue
        try:
            resolved.relative_to(ROOT)
        except ValueError:
            problems.append(f"{target}: outside the repository")
            continue
        if anchor and resolved.suffix == ".md" and unquote(anchor).lower() not in anchors(resolved):
            problems.append(f"{target}: no heading #{anchor} in {resolved.relative_to(ROOT)}")
    return problems


def quoted_counts() -> list[tuple[str, int, int]]:
    found = []
    for page in COUNT_PAGES:
        for match in COUNT.finditer(page.read_text(encoding="utf-8")):
            found.append((page.name, int(match.group(1)), int(match.group(2))))
    return found


def test_docs_exist() -> None:
    names = {page.name for page in DOCS}
    expected = {"runtime.md", "bags.md", "studies.md", "thesis-results.md", "benchmarks.md", "configurations.md",
                "conventions.md", "architecture.md", "reliability.md"}
    assert expected <= names, f"missing: {sorted(expected - names)}"


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_relative_links_resolve(page: Path) -> None:
    assert list(links(page)), f"{page.name} has no links at all: is the link pattern broken?"
    assert broken_links(page) == []


def test_slug_is_githubs() -> None:
    assert slug("Wire schema: `/slip/joint_states`") == "wire-schema-slipjoint_states"
    assert slug("`--set`, `--guess` and grid keys") == "--set---guess-and-grid-keys"
    assert slug("Actuated SLIP (ch. 2-3)") == "actuated-slip-ch-2-3"


def test_readme_is_short() -> None:
    lines = README.read_text(encoding="utf-8").splitlines()
    assert len(lines) <= README_MAX_LINES, f"README.md has {len(lines)} lines (at most {README_MAX_LINES})"


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_nothing_points_outside_the_repository(page: Path) -> None:
    text = page.read_text(encoding="utf-8")
    for forbidden in ("shared/thesis", "thesis/conventions.md", "../shared", "/work/"):
        assert forbidden not in text, f"{page.name} mentions {forbidden!r}"


def test_every_configuration_is_documented() -> None:
    """Every file in config/ by name; the generated parameter files (one per configuration, by slip-params)
    by their pattern."""
    text = (ROOT / "docs" / "configurations.md").read_text(encoding="utf-8")
    files = [p.relative_to(ROOT / "config").as_posix() for p in sorted((ROOT / "config").rglob("*.yaml"))]
    generated = {f"ros/{p.stem}.params.yaml" for p in (ROOT / "config").glob("*.yaml")}
    assert "`ros/<name>.params.yaml`" in text
    assert files and [name for name in files if name not in generated and f"`{name}`" not in text] == []


def test_every_command_is_in_the_readme() -> None:
    scripts = re.findall(r"[\"'](slip-[a-z-]+)\s*=", (ROOT / "setup.py").read_text(encoding="utf-8"))
    text = README.read_text(encoding="utf-8")
    assert scripts and [name for name in scripts if f"`{name}" not in text] == []


def test_quoted_counts_match_the_checks() -> None:
    """The counts quoted in the README and the thesis results equal the number of checks slip-check runs
    (every check passing, as the docs claim: test_check's slow test runs them all and checks that its
    summary line counts this many)."""
    from slip_sim.analysis.thesis_checks import select

    total = sum(len(case.checks) for case in select(None))
    counts = quoted_counts()
    assert any(name == "README.md" for name, _, _ in counts), "the README quotes no check count"
    assert counts and all((passed, of) == (total, total) for _, passed, of in counts), (counts, total)


#: the gains each executable of docs/parameters.md checks (module, class)
GAIN_CLASSES = {"slip-real-time": ("slip_control.laws.biped", "BipedControlParameters"),
                "slip-event-layer": ("slip_control.laws.biped", "BipedControlParameters"),
                "slip-stride-layer": ("slip_control.laws.biped", "BipedControlParameters"),
                "slip-estimator": ("slip_control.estimation", "BipedEstimatorParameters"),
                "slip-one-leg-real-time": ("slip_control.laws.trunk_slip", "TrunkSlipControlParameters")}


def test_the_parameter_table_writes_ranges_as_the_errors_do() -> None:
    """Every gain's range in docs/parameters.md is its spec's, in the notation of the error a value at an
    excluded bound gets (leg_kp: (-100000, 100000), and 100000 is refused with that same text)."""
    import importlib

    from slip_sim.shared.params import ParameterError, specs

    text = (ROOT / "docs" / "parameters.md").read_text(encoding="utf-8")
    checked = 0
    for section in text.split("\n### `")[1:]:
        executable = section.split("`", 1)[0]
        if executable not in GAIN_CLASSES:
            continue
        module, name = GAIN_CLASSES[executable]
        table = specs(getattr(importlib.import_module(module), name))
        for row in re.findall(r"^\| `(\w+)` \| double \| `[^`]*` \| ([^|]*) \|", section, re.MULTILINE):
            if row[0] in table:
                assert row[1].strip() == table[row[0]][1].describe_range(), row
                checked += 1
    assert checked >= 25
    from slip_control.laws.biped import BipedControlParameters

    leg_kp = specs(BipedControlParameters)["leg_kp"][1]
    assert "| `leg_kp` | double | `280.0` | (-100000, 100000) N m/rad |" in text
    with pytest.raises(ParameterError, match=re.escape("allowed range (-100000, 100000) N m/rad")):
        leg_kp.check(100000.0)


def test_the_readme_sample_of_run_sh_has_every_kind_of_line_a_run_prints() -> None:
    """The README's sample of ./run.sh's output is a real run's (test_ros_supervision's default run prints
    every line of it, but for PIDs, the domain id, the log directory and the wall clock): bring-up's own
    table header, the domain, processes and perturbation lines before the table, the summary's form."""
    from slip_sim.ros.bringup import HEADER

    sample = [run_independent(line) for line in readme_bringup_sample()]
    assert HEADER in sample
    starts = ["slip-bringup: ROS domain id N (...); from another shell: ROS_DOMAIN_ID=N slip-switch --list",
              "slip-bringup: active: real_time=slip_real_time, event=slip_event_layer, stride=slip_stride_layer; "
              "logs in DIR",
              "slip-bringup: processes (PID): simulator=PID, real_time=PID, event=PID, stride=PID, recorder=PID",
              "slip-bringup: perturbation d_speed=-0.2 m/s, d_trunk=+0 deg, d_trunk_rate=+0 deg/s at the section "
              "ending stride 10",
              "slip-bringup: 30 strides, 21.11 s simulated in W s wall (real-time factor R; R from the first stride "
              "on)"]
    assert [line for line in starts if line not in sample] == []
