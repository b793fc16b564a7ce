<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS profile the package's nodes load when FASTRTPS_DEFAULT_PROFILES_FILE is not set (io/node_support.py).
     A reliable writer is acknowledged only when it sends a heartbeat: every 3 s by default, or with each sample
     once its history is full. 100 ms here bounds the time to confirm a delivery: the controller's safe c_c on
     exit and deactivation (docs/rig.md), the simulator's last samples before it exits.
     A participant announces itself every 0.3 s instead of every 3 s: a node started beside running ones was
     often found by them only at the next announcement, 2.8 s after its start instead of 0.5 s (docs/benchmarks.md,
     "Figures behind choices"). Nothing else changes. -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="gyropto_ros_default_participant" is_default_profile="true">
    <rtps>
      <builtin>
        <discovery_config>
          <leaseAnnouncement><sec>0</sec><nanosec>300000000</nanosec></leaseAnnouncement>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
  <data_writer profile_name="gyropto_ros_default_writer" is_default_profile="true">
    <times>
      <heartbeatPeriod><sec>0</sec><nanosec>100000000</nanosec></heartbeatPeriod>
    </times>
  </data_writer>
</profiles>
