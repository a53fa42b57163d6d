<?xml version="1.0" encoding="UTF-8" ?>
<!--
  The rig's Fast DDS defaults (rig_runtime.ros_environment points FASTRTPS_DEFAULT_PROFILES_FILE
  here unless the user set it). One change from Fast DDS's defaults: a reliable writer announces
  what it holds every 0.1 s instead of every 3 s. A node waits for its readers to acknowledge its
  last messages before it exits (RigNode.flush_publishers), and readers acknowledge on a heartbeat,
  so with the 3 s default every node's exit waited for the next one (what it cost and gave back:
  docs/reliability.md, "Constants"). Lost samples are also repaired sooner. QoS policies are not
  set here: the nodes' own QoS (rig_topics) apply on top of this profile.
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <data_writer profile_name="rig_default_writer" is_default_profile="true">
      <times>
        <heartbeatPeriod>
          <sec>0</sec>
          <nanosec>100000000</nanosec>
        </heartbeatPeriod>
      </times>
    </data_writer>
  </profiles>
</dds>
