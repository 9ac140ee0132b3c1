<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS participant profile of every bottleflip process (scripts/env.sh sets
  FASTRTPS_DEFAULT_PROFILES_FILE / FASTDDS_DEFAULT_PROFILES_FILE to this file).
  Only discovery timing is changed here; the transport stays what
  FASTDDS_BUILTIN_TRANSPORTS says (SHM: shared memory only).

  - initialAnnouncements: a new participant announces itself 20 times, 50 ms
    apart (Fast DDS default: 5 times, 100 ms apart), so a new client (the
    `ros2` command, a restarted node) is found within ~1 s even when some
    announcements are lost on a loaded machine; after them the next
    announcement would only come with the periodic one below.
  - leaseAnnouncement 1 s (default 3 s): the periodic announcement, which
    also repairs a discovery whose first messages were lost.
  - leaseDuration 5 s (default 20 s): a participant not heard from for 5 s
    (a killed node) is dropped from the graph, with its services and topics.
  Measured in bench/results/discovery.json (bench/bench_discovery.py).
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <participant profile_name="bottleflip_participant" is_default_profile="true">
      <rtps>
        <builtin>
          <discovery_config>
            <initialAnnouncements>
              <count>20</count>
              <period><sec>0</sec><nanosec>50000000</nanosec></period>
            </initialAnnouncements>
            <leaseDuration><sec>5</sec><nanosec>0</nanosec></leaseDuration>
            <leaseAnnouncement><sec>1</sec><nanosec>0</nanosec></leaseAnnouncement>
          </discovery_config>
        </builtin>
      </rtps>
    </participant>
  </profiles>
</dds>
