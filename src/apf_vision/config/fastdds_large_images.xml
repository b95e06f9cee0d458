<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS profile for camera images. A 640x480 bgr8 image is 921,600 bytes, more than the
     default 512 KB shared-memory segment, so Fast DDS sends it over UDP loopback in ~14 fragments;
     with the default 212 KB socket receive buffer a best-effort subscriber then loses about half
     the frames (measured: 9 of 15 fps, 16 of 30 fps reach detector_node). A 16 MB segment keeps
     images in shared memory (measured: 15 of 15, 30 of 30). This is config/fastdds_fast_discovery.xml
     (same discovery settings) plus the two transports. Use it with
     FASTRTPS_DEFAULT_PROFILES_FILE=$PWD/src/apf_vision/config/fastdds_large_images.xml -->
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
