<?xml version="1.0" encoding="UTF-8" ?>
<!-- Default Fast DDS participant profile for the stack: more frequent initial announcements so that
     nodes started a moment apart discover each other in well under a second (the Fast DDS default,
     5 announcements then one every 3 s, makes it take 3 s about half the time). Discovery stays on
     loopback through ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, which env.sh sets. -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="apf_fast_discovery" is_default_profile="true">
    <rtps>
      <builtin>
        <discovery_config>
          <initialAnnouncements>
            <count>10</count>
            <period><sec>0</sec><nanosec>100000000</nanosec></period>
          </initialAnnouncements>
          <leaseAnnouncement><sec>0</sec><nanosec>500000000</nanosec></leaseAnnouncement>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
</profiles>
