"""The project's Fast DDS profile: shipped, well formed, the default unless the user's."""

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
