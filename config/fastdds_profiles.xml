<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS profile the package's nodes load when FASTRTPS_DEFAULT_PROFILES_FILE is not set (io/node_support.py).
     A reliable writer is acknowledged only when it sends a heartbeat: every 3 s by default, or with each sample
     once its history is full. 100 ms here bounds the time to confirm a delivery: the controller's safe c_c on
     exit and deactivation (docs/rig.md), the simulator's last samples before it exits. Nothing else changes. -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <data_writer profile_name="gyropto_ros_default_writer" is_default_profile="true">
    <times>
      <heartbeatPeriod><sec>0</sec><nanosec>100000000</nanosec></heartbeatPeriod>
    </times>
  </data_writer>
</profiles>
