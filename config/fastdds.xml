<?xml version="1.0" encoding="UTF-8" ?>
<!-- The stack's default Fast DDS participant profile (env.sh sets FASTRTPS_DEFAULT_PROFILES_FILE).
     1. Discovery: more frequent initial announcements, so nodes started a moment apart discover each
        other in about 1 s at worst instead of 3 s (measured, README "Development").
     2. Images: a 640x480 bgr8 image is 921,600 bytes, more than the default 512 KB shared-memory
        segment, so Fast DDS would send it over UDP loopback in ~14 fragments, and with the default
        212 KB socket receive buffer a best-effort subscriber loses about half the frames (measured:
        7 of 15 fps reach detector_node). A 16 MB segment keeps images in shared memory (15 of 15).
     3. UDP only on 127.0.0.1, matching ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST. For a robot whose
        nodes span several hosts, use a profile without the whitelist and SUBNET discovery. -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>apf_shm</transport_id>
      <type>SHM</type>
      <segment_size>16777216</segment_size>
    </transport_descriptor>
    <transport_descriptor>
      <transport_id>apf_udp</transport_id>
      <type>UDPv4</type>
      <sendBufferSize>4194304</sendBufferSize>
      <receiveBufferSize>4194304</receiveBufferSize>
      <interfaceWhiteList><address>127.0.0.1</address></interfaceWhiteList>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="apf_fast_discovery" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>apf_shm</transport_id>
        <transport_id>apf_udp</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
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
