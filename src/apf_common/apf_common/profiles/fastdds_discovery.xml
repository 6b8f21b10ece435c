<?xml version="1.0" encoding="UTF-8" ?>
<!--
  The default Fast DDS participant profile of every process of the stack (apf_common.dds):
  a longer, denser burst of initial announcements (20, 25 ms apart) and a participant
  announcement every 0.2 s instead of every 3 s. On a loaded start-up a participant can
  miss the first announcements of the others and otherwise finds them only at the next
  periodic one, about 3 s later (docs/mission.md, 'Where the wall time goes'). The lease
  stays at the default 20 s. And a reliable writer's periodic heartbeat every 0.1 s
  instead of every 3 s: a stopping node waits for its readers to acknowledge what it
  published (apf_common.node_main.wait_for_readers), and the last samples of a stream
  are acknowledged at the next heartbeat. A user's own FASTRTPS_DEFAULT_PROFILES_FILE
  takes precedence.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="fast_discovery" is_default_profile="true">
    <rtps>
      <builtin>
        <discovery_config>
          <initialAnnouncements>
            <count>20</count>
            <period><nanosec>25000000</nanosec></period>
          </initialAnnouncements>
          <leaseAnnouncement><nanosec>200000000</nanosec></leaseAnnouncement>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
  <data_writer profile_name="fast_acknowledgments" is_default_profile="true">
    <times>
      <heartbeatPeriod><nanosec>100000000</nanosec></heartbeatPeriod>
    </times>
  </data_writer>
</profiles>
