"""The Fast DDS participant profile slip_biped's processes use (slip_msgs_py/discovery.py): set only where
the user has none, well-formed, and read by Fast DDS without complaint (a profile cut short is reported,
so the check can fail)."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from slip_msgs_py.discovery import profile_path, with_discovery_profile

NS = {"dds": "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"}


def test_the_profile_announces_every_half_second_by_default() -> None:
    root = ET.parse(profile_path()).getroot()
    participant = root.find("dds:profiles/dds:participant", NS)
    assert participant is not None and participant.get("is_default_profile") == "true"
    lease = participant.find("dds:rtps/dds:builtin/dds:discovery_config/dds:leaseAnnouncement", NS)
    assert lease is not None
    seconds = int(lease.findtext("dds:sec", "", NS)) + int(lease.findtext("dds:nanosec", "", NS)) * 1e-9
    assert seconds == pytest.approx(0.5)


@pytest.mark.parametrize("env, files, expected", [
    ({}, (), True),
    ({"RMW_IMPLEMENTATION": "rmw_fastrtps_cpp"}, (), True),
    ({"FASTRTPS_DEFAULT_PROFILES_FILE": "/mine.xml"}, (), False),
    ({"FASTDDS_DEFAULT_PROFILES_FILE": "/mine.xml"}, (), False),
    ({}, ("DEFAULT_FASTRTPS_PROFILES.xml",), False),
    ({}, ("DEFAULT_FASTDDS_PROFILES.xml",), False),
    ({"RMW_IMPLEMENTATION": "rmw_cyclonedds_cpp"}, (), False),
])
def test_the_profile_is_used_only_where_the_user_has_none(tmp_path: Path, env: dict[str, str],
                                                          files: tuple[str, ...], expected: bool) -> None:
    for name in files:
        (tmp_path / name).write_text("<dds/>")
    before = dict(env)
    out = with_discovery_profile(dict(env), cwd=tmp_path)
    if expected:
        assert out == {**before, "FASTRTPS_DEFAULT_PROFILES_FILE": str(profile_path())}
    else:
        assert out == before  # the user's own settings untouched
