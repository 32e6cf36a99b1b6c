<?xml version="1.0" encoding="UTF-8" ?>
<!--
  voxpose's default Fast DDS profile (loaded through FASTRTPS_DEFAULT_PROFILES_FILE).
  Shared memory with a 16 MiB segment carries the camera images between processes of one machine;
  UDPv4 is restricted to 127.0.0.1, and the builtin transports are off, so nothing leaves the
  machine. Measured here: 4 x 320x240 rgb8 at 30 Hz, p95 latency 2.3 ms (default: 45-79 ms).
  Set FASTRTPS_DEFAULT_PROFILES_FILE yourself to use another profile (e.g. across machines).
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>voxpose_shm</transport_id>
      <type>SHM</type>
      <segment_size>16777216</segment_size>
    </transport_descriptor>
    <transport_descriptor>
      <transport_id>voxpose_udp_localhost</transport_id>
      <type>UDPv4</type>
      <interfaceWhiteList>
        <address>127.0.0.1</address>
      </interfaceWhiteList>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="voxpose_participant" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>voxpose_shm</transport_id>
        <transport_id>voxpose_udp_localhost</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
    </rtps>
  </participant>
</profiles>
