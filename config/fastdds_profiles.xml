<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS profile of the vocaltract nodes (rmw_fastrtps_cpp, the ROS 2 Jazzy default).
  Every node's main (vocaltract_ros.spin.init) points FASTRTPS_DEFAULT_PROFILES_FILE here
  unless FASTRTPS_DEFAULT_PROFILES_FILE or FASTDDS_DEFAULT_PROFILES_FILE is already set;
  rmw_fastrtps starts every participant and writer from these default profiles, then applies
  the ROS QoS and discovery range. Measured with bench_flood (a 10-20 kHz flood of Commands
  on the paced simulator with the recorder), on the shared 2-core machine.

  Transports: Fast DDS's own two (shared memory and UDPv4), the shared-memory one with a
  deeper port. A process's port holds the samples sent to it that its receiving thread has
  not taken yet; when it is full, a sample is dropped and only a repair brings it back. The
  default 512 samples are 25 ms of a 20 kHz flood: a process short of CPU for longer dropped
  samples, and a keep-last-1000 writer (the commander's QoS) had overwritten some of them
  before the repair (895-10,950 of 100,000 flood Commands missing from the bag). With 16384
  (0.8 s of the flood; the 8 MB segment holds them): none missing, even with the machine's
  load average at 4-5.

  heartbeatPeriod: a reliable writer with unacknowledged samples sends a heartbeat this
  often, and a reader asks again for the samples it lacks only on a heartbeat. A dropped
  sample was therefore delivered up to Fast DDS's default period of 3 s late: /clock and
  articulator_state stopped in the recorder's bag for 1.3-3.7 s. At 50 ms: 0.06 s at most on
  a quiet machine. A writer whose samples are all acknowledged sends no periodic heartbeat.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>vocaltract_shm</transport_id>
      <type>SHM</type>
      <segment_size>8388608</segment_size>
      <port_queue_capacity>16384</port_queue_capacity>
    </transport_descriptor>
    <transport_descriptor>
      <transport_id>vocaltract_udp</transport_id>
      <type>UDPv4</type>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="vocaltract_default_participant" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>vocaltract_shm</transport_id>
        <transport_id>vocaltract_udp</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
    </rtps>
  </participant>
  <data_writer profile_name="vocaltract_default_writer" is_default_profile="true">
    <times>
      <heartbeatPeriod>
        <sec>0</sec>
        <nanosec>50000000</nanosec>
      </heartbeatPeriod>
    </times>
  </data_writer>
</profiles>
