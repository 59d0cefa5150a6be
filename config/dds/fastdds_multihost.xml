<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS profile for the arm graph across machines (ROS 2 Jazzy, rmw_fastrtps_cpp).

    export FASTRTPS_DEFAULT_PROFILES_FILE=$PWD/config/dds/fastdds_multihost.xml   # Jazzy: Fast DDS 2.14
    export FASTDDS_DEFAULT_PROFILES_FILE=$FASTRTPS_DEFAULT_PROFILES_FILE          # Fast DDS 3 (Kilted on)
    export ROS_DOMAIN_ID=42          # the same on every machine
    export ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET

  * UDPv4 only: no shared-memory transport, so what two machines exchange is what
    one machine's processes exchange too (one configuration to test).
  * initialPeersList: the address of every machine of the graph (this one included),
    for networks where multicast discovery does not pass (Wi-Fi, VPNs, cloud).
    Replace PEER_1 .. PEER_3 with the machines' addresses, one <locator> each; with
    working multicast the list can go (or use ROS_STATIC_PEERS="a;b;c" instead).
  * leaseAnnouncement 0.5 s: a participant that joins late is matched within half a
    second instead of waiting for the next default announcement (3 s).
  * leaseDuration 10 s: a link that drops for a few seconds does not remove the
    participants; the graph resumes where it was when the link returns.
  * heartbeatPeriod 10 ms on every writer, no response delays: a reliable sample lost on
    the wire is repaired within about 10 ms.  With the default 3 s a lockstep graph
    stalls on a lost sample (it sends nothing new that would carry a heartbeat) until
    the simulator's command_timeout gives up and applies the safe torque.
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>arm_udp</transport_id>
        <type>UDPv4</type>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="arm_multihost" is_default_profile="true">
      <rtps>
        <userTransports>
          <transport_id>arm_udp</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
        <builtin>
          <discovery_config>
            <leaseDuration><sec>10</sec></leaseDuration>
            <leaseAnnouncement><sec>0</sec><nanosec>500000000</nanosec></leaseAnnouncement>
          </discovery_config>
          <initialPeersList>
            <locator><udpv4><address>PEER_1</address></udpv4></locator>
            <locator><udpv4><address>PEER_2</address></udpv4></locator>
            <locator><udpv4><address>PEER_3</address></udpv4></locator>
          </initialPeersList>
        </builtin>
      </rtps>
    </participant>
    <data_writer profile_name="arm_writer" is_default_profile="true">
      <times>
        <heartbeatPeriod><sec>0</sec><nanosec>10000000</nanosec></heartbeatPeriod>
        <nackResponseDelay><sec>0</sec><nanosec>0</nanosec></nackResponseDelay>
      </times>
    </data_writer>
    <data_reader profile_name="arm_reader" is_default_profile="true">
      <times>
        <heartbeatResponseDelay><sec>0</sec><nanosec>0</nanosec></heartbeatResponseDelay>
      </times>
    </data_reader>
  </profiles>
</dds>
