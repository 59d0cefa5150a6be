<?xml version="1.0" encoding="UTF-8" ?>
<!--
  The arm nodes' default Fast DDS profile on one machine (Jazzy, rmw_fastrtps_cpp):
  every node process of the arm packages applies it unless FASTRTPS_DEFAULT_PROFILES_FILE
  (or FASTDDS_DEFAULT_PROFILES_FILE) names another, such as config/dds/fastdds_multihost.xml.

  Only the reliable writers' heartbeats change (10 ms instead of 3 s, no response
  delays): a reliable sample that is lost (a busy machine can drop one between two
  processes) is repaired within about 10 ms.  With the default a lockstep graph stalls
  on it - the writer sends nothing new that would carry a heartbeat - until the
  simulator's command_timeout applies the safe torque.

  Transports and discovery stay the defaults (a participant's lease: 20 s, so a
  lockstep simulator tells a controller that died or stopped within 20 s).
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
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
