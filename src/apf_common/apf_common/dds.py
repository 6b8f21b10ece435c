"""The DDS settings every process of the stack starts with.

Fast DDS reads its default participant profile from the file that
``FASTRTPS_DEFAULT_PROFILES_FILE`` names when the first participant is created, so this
is set before ``rclpy.init`` and is inherited by every process a runner starts.
"""

from __future__ import annotations

import os
from importlib import resources
from pathlib import Path

PROFILES_VARIABLE = 'FASTRTPS_DEFAULT_PROFILES_FILE'


def discovery_profile() -> Path:
    """The project's Fast DDS profile: faster participant announcements (the file says
    why and what)."""
    return Path(str(resources.files('apf_common').joinpath('profiles/fastdds_discovery.xml')))


def use_discovery_profile() -> str:
    """Make the project's profile this process's default, unless the user names one of
    their own in ``FASTRTPS_DEFAULT_PROFILES_FILE``; returns the file in effect."""
    return os.environ.setdefault(PROFILES_VARIABLE, str(discovery_profile()))
