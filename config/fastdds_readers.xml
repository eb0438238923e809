<?xml version="1.0" encoding="UTF-8"?>
<!-- Fast DDS (Jazzy's default middleware) caps a reader's history at 5000 samples (its
     default resource limits), whatever depth the ROS QoS asks for: a reader more than 5 s
     behind a 1 kHz stream loses the rest. This default reader profile lifts the cap; the
     QoS depth of each subscription still bounds it. Loaded by every node of the project
     (torque_control_ros.node_runtime) unless FASTRTPS_DEFAULT_PROFILES_FILE is set. -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <data_reader profile_name="torque_control_readers" is_default_profile="true">
      <topic>
        <resourceLimitsQos>
          <max_samples>1000000</max_samples>
          <max_samples_per_instance>1000000</max_samples_per_instance>
          <allocated_samples>100</allocated_samples>
        </resourceLimitsQos>
      </topic>
    </data_reader>
  </profiles>
</dds>
