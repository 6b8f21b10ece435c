"""The project's Fast DDS profile: shipped, well formed, the default unless the user's."""

import os
import xml.etree.ElementTree as ET

from apf_common import dds

NS = '{http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles}'


def test_the_profile_is_a_default_participant_profile_with_faster_announcements():
    root = ET.parse(dds.discovery_profile()).getroot()
    (participant,) = root.findall(f'{NS}participant')
    assert participant.get('is_default_profile') == 'true'
    config = participant.find(f'{NS}rtps/{NS}builtin/{NS}discovery_config')
    lease = config.find(f'{NS}leaseAnnouncement/{NS}nanosec')
    assert int(lease.text) == 200_000_000  # 0.2 s, against Fast DDS's 3 s
    initial = config.find(f'{NS}initialAnnouncements')
    assert int(initial.find(f'{NS}count').text) == 20
    assert int(initial.find(f'{NS}period/{NS}nanosec').text) == 25_000_000
    # The writers' heartbeat: a stopping node's wait for acknowledgments ends within 0.1 s.
    (writer,) = root.findall(f'{NS}data_writer')
    assert writer.get('is_default_profile') == 'true'
    beat = writer.find(f'{NS}times/{NS}heartbeatPeriod/{NS}nanosec')
    assert int(beat.text) == 100_000_000
    # Nothing else: the transports stay rmw_fastrtps's (it sets them for LOCALHOST).
    assert config.find(f'{NS}leaseDuration') is None
    assert participant.find(f'{NS}rtps/{NS}userTransports') is None


def test_the_user_profile_wins(monkeypatch, tmp_path):
    monkeypatch.delenv(dds.PROFILES_VARIABLE, raising=False)
    assert dds.use_discovery_profile() == str(dds.discovery_profile())
    own = tmp_path / 'mine.xml'
    monkeypatch.setenv(dds.PROFILES_VARIABLE, str(own))
    assert dds.use_discovery_profile() == str(own)


def test_a_large_graph_under_localhost_gets_a_wider_announcement_range(monkeypatch, tmp_path):
    monkeypatch.setattr(dds.tempfile, 'gettempdir', lambda: str(tmp_path))
    monkeypatch.delenv(dds.PROFILES_VARIABLE, raising=False)
    monkeypatch.setenv(dds.RANGE_VARIABLE, 'LOCALHOST')
    # One vehicle's mission (six processes) keeps the plain profile.
    assert dds.use_discovery_profile(6) == str(dds.discovery_profile())
    # A fleet of 16: 4 processes a vehicle, the simulator, the recorder and the runner.
    chosen = dds.use_discovery_profile(4 * 16 + 3)
    assert chosen != str(dds.discovery_profile())
    root = ET.parse(chosen).getroot()
    descriptor = root.find(f'{NS}transport_descriptors/{NS}transport_descriptor')
    assert descriptor.find(f'{NS}type').text == 'UDPv4'
    peers = int(descriptor.find(f'{NS}maxInitialPeersRange').text)
    assert peers >= 4 * 16 + 3 + dds.PEER_MARGIN and peers % 16 == 0
    (participant,) = root.findall(f'{NS}participant')
    used = participant.find(f'{NS}rtps/{NS}userTransports/{NS}transport_id').text
    assert used == descriptor.find(f'{NS}transport_id').text
    # The plain profile's settings are all still there.
    lease = participant.find(f'{NS}rtps/{NS}builtin/{NS}discovery_config/{NS}leaseAnnouncement')
    assert int(lease.find(f'{NS}nanosec').text) == 200_000_000
    assert os.environ[dds.PROFILES_VARIABLE] == chosen  # what the started processes inherit
    # Other ranges discover by multicast: no limit, the plain profile.
    monkeypatch.delenv(dds.PROFILES_VARIABLE)
    monkeypatch.setenv(dds.RANGE_VARIABLE, 'SUBNET')
    assert dds.use_discovery_profile(67) == str(dds.discovery_profile())
    # The user's own profile still wins.
    own = tmp_path / 'mine.xml'
    monkeypatch.setenv(dds.PROFILES_VARIABLE, str(own))
    monkeypatch.setenv(dds.RANGE_VARIABLE, 'LOCALHOST')
    assert dds.use_discovery_profile(67) == str(own)
