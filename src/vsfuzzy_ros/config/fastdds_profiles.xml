<?xml version="1.0" encoding="UTF-8"?>
<!--
  Fast DDS defaults for the vsfuzzy graph (FASTRTPS_DEFAULT_PROFILES_FILE; the scripts and the
  experiment runner set it when the user has not).  Only the reliability timers change; every QoS
  policy still comes from the nodes (rmw_fastrtps applies ROS QoS over these defaults).

  Why: a lock-step sample waits for four messages in turn.  With Fast DDS's default heartbeat period
  of 3 s a single lost UDP datagram (a lossy link between two hosts) stalls the whole graph for up
  to 3 s; at 2 % loss the 200 mm/s square did not finish in 120 s.  A 5 ms heartbeat (one sample)
  and immediate NACK responses repair a loss within milliseconds: at 2 % loss both ways between two
  network namespaces the square runs at about 70 % of its loss-free speed.  Applied only when the
  graph may span hosts: on one host (shared memory) nothing is lost and the heartbeats cost about
  15 % of the lock-step speed.
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <data_writer profile_name="vsfuzzy_default_writer" is_default_profile="true">
      <times>
        <initialHeartbeatDelay><sec>0</sec><nanosec>2000000</nanosec></initialHeartbeatDelay>
        <heartbeatPeriod><sec>0</sec><nanosec>5000000</nanosec></heartbeatPeriod>
        <nackResponseDelay><sec>0</sec><nanosec>0</nanosec></nackResponseDelay>
      </times>
    </data_writer>
    <data_reader profile_name="vsfuzzy_default_reader" is_default_profile="true">
      <times>
        <initialAcknackDelay><sec>0</sec><nanosec>5000000</nanosec></initialAcknackDelay>
        <heartbeatResponseDelay><sec>0</sec><nanosec>0</nanosec></heartbeatResponseDelay>
      </times>
    </data_reader>
  </profiles>
</dds>
