<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS profile of the vocaltract nodes (rmw_fastrtps_cpp, the ROS 2 Jazzy default).
  Every node's main (vocaltract_ros.spin.init) points FASTRTPS_DEFAULT_PROFILES_FILE here
  unless FASTRTPS_DEFAULT_PROFILES_FILE or FASTDDS_DEFAULT_PROFILES_FILE is already set;
  rmw_fastrtps starts every writer from this default profile, then applies the ROS QoS.

  heartbeatPeriod: a reliable writer with unacknowledged samples sends a heartbeat this
  often, and a reader resends its request for missing samples only on a heartbeat. A
  sample lost on the way (a reader's shared-memory port full while its process was short
  of CPU) was therefore delivered up to Fast DDS's default period of 3 s late: under a
  20 kHz flood of Commands, /clock and articulator_state stopped in the recorder's bag for
  1.3-3.7 s (bench_flood). At 50 ms: 0.04 s at most, nothing lost (bench_flood). A
  writer whose samples are all acknowledged sends no periodic heartbeat.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <data_writer profile_name="vocaltract_default_writer" is_default_profile="true">
    <times>
      <heartbeatPeriod>
        <sec>0</sec>
        <nanosec>50000000</nanosec>
      </heartbeatPeriod>
    </times>
  </data_writer>
</profiles>
