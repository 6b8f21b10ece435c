"""The DDS settings every process of the stack starts with.

Fast DDS reads its default participant profile from the file that
``FASTRTPS_DEFAULT_PROFILES_FILE`` names when the first participant is created, so this
is set before ``rclpy.init`` and is inherited by every process a runner starts.

Under ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``, rmw_fastrtps (Jazzy) announces a
participant to the discovery ports of the first ``LOCALHOST_PEERS`` participant ids of
the host only (its UDP transport's ``maxInitialPeersRange``), and ids are taken host-wide:
two participants beyond them never find each other. A fleet of 16 vehicles is 67
processes; flown so, a third of its controllers were never seen by the simulator. A
graph that large gets a profile whose own UDP transport announces to enough ids
(:func:`use_discovery_profile`); a small one keeps the plain profile, whose
announcements stay few.
"""

from __future__ import annotations

import os
import tempfile
from importlib import resources
from pathlib import Path

PROFILES_VARIABLE = 'FASTRTPS_DEFAULT_PROFILES_FILE'
RANGE_VARIABLE = 'ROS_AUTOMATIC_DISCOVERY_RANGE'
LOCALHOST_PEERS = 32  # rmw_fastrtps's maxInitialPeersRange under LOCALHOST
PEER_MARGIN = 16  # ids other processes of the host (other missions, tools) may hold
WIDE_PROFILES = 'apf_fastdds_profiles'  # folder of the wide profiles, in the temp folder
_PROFILES_TAG = '<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">\n'
_RTPS_TAG = '    <rtps>\n'


def discovery_profile() -> Path:
    """The project's Fast DDS profile: faster participant announcements (the file says
    why and what)."""
    return Path(str(resources.files('apf_common').joinpath('profiles/fastdds_discovery.xml')))


def peers_needed(participants: int) -> int:
    """The participant ids a graph of ``participants`` must announce to on this host
    (with a margin for the host's other processes, rounded up to 16); 0: the rmw's do."""
    wanted = participants + PEER_MARGIN
    if wanted <= LOCALHOST_PEERS:
        return 0
    return -(-wanted // 16) * 16


def wide_profile(peers: int) -> Path:
    """The project's profile plus a UDP transport that announces to ``peers`` participant
    ids, written once into the temp folder (rmw_fastrtps adds its own transports after a
    profile's, and Fast DDS announces on each: the widest range counts)."""
    folder = Path(tempfile.gettempdir()) / WIDE_PROFILES
    path = folder / f'fastdds_discovery_{peers}_peers.xml'
    if path.is_file():
        return path
    text = discovery_profile().read_text()
    transport = (
        '  <transport_descriptors>\n'
        '    <transport_descriptor>\n'
        '      <transport_id>udp_wide_discovery</transport_id>\n'
        '      <type>UDPv4</type>\n'
        f'      <maxInitialPeersRange>{peers}</maxInitialPeersRange>\n'
        '    </transport_descriptor>\n'
        '  </transport_descriptors>\n'
    )
    user = '      <userTransports>\n        <transport_id>udp_wide_discovery</transport_id>\n'
    user += '      </userTransports>\n'
    if _PROFILES_TAG not in text or _RTPS_TAG not in text:
        raise RuntimeError(f'{discovery_profile()}: not the profile this module expects')
    text = text.replace(_PROFILES_TAG, _PROFILES_TAG + transport, 1)
    text = text.replace(_RTPS_TAG, _RTPS_TAG + user, 1)
    folder.mkdir(parents=True, exist_ok=True)
    partial = path.with_suffix(f'.{os.getpid()}.tmp')
    partial.write_text(text)
    partial.replace(path)  # atomic: another process may write the same file meanwhile
    return path


def _ours(value: str) -> bool:
    path = Path(value)
    return path == discovery_profile() or path.parent.name == WIDE_PROFILES


def use_discovery_profile(participants: int = 0) -> str:
    """Make the project's profile this process's default, unless the user names one of
    their own in ``FASTRTPS_DEFAULT_PROFILES_FILE``; returns the file in effect.

    ``participants``: how many DDS participants (processes) the caller's graph will have;
    under the LOCALHOST discovery range, more than the rmw announces to (less a margin)
    get :func:`wide_profile` (the processes this one starts inherit it)."""
    current = os.environ.get(PROFILES_VARIABLE)
    if current and not _ours(current):
        return current
    peers = peers_needed(participants)
    if peers and os.environ.get(RANGE_VARIABLE, '').upper() == 'LOCALHOST':
        chosen = str(wide_profile(peers))
    elif current:
        return current  # already ours (a wide one stays for the graph that set it)
    else:
        chosen = str(discovery_profile())
    os.environ[PROFILES_VARIABLE] = chosen
    return chosen
