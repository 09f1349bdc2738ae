<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS participant profile the quad_ros processes start with, unless
  FASTRTPS_DEFAULT_PROFILES_FILE or FASTDDS_DEFAULT_PROFILES_FILE is set already
  (quad_ros/dds.py). Discovery only; everything else is Fast DDS's default.

  A new participant announces itself 10 times 50 ms apart, then every second
  (Fast DDS: 5 times 100 ms apart, then every 3 s). A participant whose first
  announcements were missed was found only at the next periodic one: with 7
  nodes running, an eighth process found all of them after 1.9 s (median of
  10, at most 3.2 s); with this profile 0.2 s (at most 0.9 s).
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="quad_ros_discovery" is_default_profile="true">
    <rtps>
      <builtin>
        <discovery_config>
          <initialAnnouncements>
            <count>10</count>
            <period><nanosec>50000000</nanosec></period>
          </initialAnnouncements>
          <leaseAnnouncement><sec>1</sec></leaseAnnouncement>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
</profiles>
