<?xml version="1.0" encoding="UTF-8" ?>
<!--
  The arm nodes' default Fast DDS profile on one machine (Jazzy, rmw_fastrtps_cpp):
  every node process of the arm packages applies it unless FASTRTPS_DEFAULT_PROFILES_FILE
  (or FASTDDS_DEFAULT_PROFILES_FILE) names another, such as config/dds/fastdds_multihost.xml.

  The reliable writers' heartbeats are faster (10 ms instead of 3 s, no response
  delays): a reliable sample that is lost (a busy machine can drop one between two
  processes) is repaired within about 10 ms.  With the default a lockstep graph stalls
  on it - the writer sends nothing new that would carry a heartbeat - until the
  simulator's command_timeout applies the safe torque.

  The shared-memory transport gets a deeper port (4,096 messages instead of 512) and a
  larger segment (8 MiB instead of 512 KiB): a 1 kHz graph sends a reader about 5,000
  messages a second, so the default port holds 0.1 s, and a reader that stops for longer
  (a recorder's garbage collection, a busy machine) overflowed it: its messages were
  dropped and repaired later, out of order (the recorder then took its own graph's
  setpoints and poses for another's). Stopping the
  recorder for 0.5 s every 15 s in a composed soak: 3,631 messages refused with the
  default port, none with this one. UDP stays the default transport.

  Discovery stays the default (a participant's lease: 20 s, so a lockstep simulator
  tells a controller that died or stopped within 20 s).
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>arm_shm</transport_id>
        <type>SHM</type>
        <segment_size>8388608</segment_size>
        <port_queue_capacity>4096</port_queue_capacity>
      </transport_descriptor>
      <transport_descriptor>
        <transport_id>arm_udp</transport_id>
        <type>UDPv4</type>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="arm_participant" is_default_profile="true">
      <rtps>
        <userTransports>
          <transport_id>arm_shm</transport_id>
          <transport_id>arm_udp</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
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
