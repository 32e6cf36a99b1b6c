<?xml version="1.0" encoding="UTF-8" ?>
<!--
  voxpose's Fast DDS profile for a graph across machines (issue 18; README "Across hosts").
  UDPv4 only: shared memory does not cross machines (and between network namespaces of one
  machine it would bypass the links the multi-host test exists to exercise). Discovery is unicast
  to the peers listed in ROS_STATIC_PEERS, with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST: no
  multicast leaves any host. Large socket buffers: a burst of four cameras' silhouettes is not lost.
  Use: FASTRTPS_DEFAULT_PROFILES_FILE=<this file> ROS_STATIC_PEERS="10.0.0.2;10.0.0.3" on every host.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>voxpose_udp_hosts</transport_id>
      <type>UDPv4</type>
      <sendBufferSize>4194304</sendBufferSize>
      <receiveBufferSize>4194304</receiveBufferSize>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="voxpose_hosts_participant" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>voxpose_udp_hosts</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
    </rtps>
  </participant>
</profiles>
