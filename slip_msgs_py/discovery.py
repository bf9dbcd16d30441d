"""How slip_biped's processes find each other: a Fast DDS participant profile that announces every
participant every 0.5 s (``config/ros/fastdds_discovery.xml``; Fast DDS's default is 3 s).

Processes started together (a bring-up's five) often missed each other's first announcements and met
only at the next periodic one: the bring-up waited 3.6 s for the simulator's service in 3 of 5 runs,
0.9-1.4 s with the profile (docs/runtime.md#discovery). The profile is used only where the user has
none: no ``FASTRTPS_DEFAULT_PROFILES_FILE`` / ``FASTDDS_DEFAULT_PROFILES_FILE`` in the environment, no
``DEFAULT_FASTRTPS_PROFILES.xml`` / ``DEFAULT_FASTDDS_PROFILES.xml`` in the working directory (Fast DDS
would read those), and Fast DDS as the middleware.
"""

from __future__ import annotations

import os
from collections.abc import MutableMapping
from pathlib import Path

PROFILE_VARIABLES = ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")
WORKING_DIRECTORY_PROFILES = ("DEFAULT_FASTRTPS_PROFILES.xml", "DEFAULT_FASTDDS_PROFILES.xml")
FAST_DDS = ("", "rmw_fastrtps_cpp", "rmw_fastrtps_dynamic_cpp")


def profile_path() -> Path:
    """The shipped profile."""
    from slip_sim.config import share_dir

    return share_dir() / "config" / "ros" / "fastdds_discovery.xml"


def with_discovery_profile(env: MutableMapping[str, str], cwd: Path | None = None) -> MutableMapping[str, str]:
    """``env`` with the shipped profile set where the user has none (see the module's docstring)."""
    folder = Path.cwd() if cwd is None else cwd
    profile = profile_path()
    if (env.get("RMW_IMPLEMENTATION", "") in FAST_DDS and not any(env.get(v) for v in PROFILE_VARIABLES)
            and not any((folder / name).exists() for name in WORKING_DIRECTORY_PROFILES) and profile.is_file()):
        env["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(profile)
    return env


def use_discovery_profile() -> None:
    """This process's participants use the shipped profile where the user has none: call it before
    ``rclpy.init`` (Fast DDS reads the profile with its first participant)."""
    with_discovery_profile(os.environ)
