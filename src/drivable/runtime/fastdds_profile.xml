<?xml version="1.0" encoding="UTF-8" ?>
<!-- drivable's own Fast DDS profile (drivable run --ros2 on rmw_fastrtps_cpp), loaded only
     where the user has none (FASTDDS_DEFAULT_PROFILES_FILE / FASTRTPS_DEFAULT_PROFILES_FILE
     unset). It changes drivable's side only, so that a stock node at ROS defaults gets its
     clouds and sends it its own:
     - shared memory with a 16 MB segment (Fast DDS' default: 512 KB). A writer's fragments
       live in its own segment until the reader has taken them; a 1.6 MB labelled cloud on
       three topics does not fit in 512 KB, and a best-effort reader then loses it.
     - the reader of a LiDAR's clouds (its topic's name, as given) takes them over UDP into
       an 8 MB receive buffer (0.0.0.0: on every interface). A stock LiDAR driver's writer
       has the default 512 KB segment, too small for a 2 MB cloud; over UDP it arrives
       whole. Only that reader: made the default of every reader, the profile broke Fast
       DDS' type lookup, and a stock node's graph lost the maps' endpoints.
     Measured: benchmarks/ros2_delivery.py (issue #44). -->
<dds xmlns="http://www.eprosima.com">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>drivable_shm</transport_id>
        <type>SHM</type>
        <segment_size>16777216</segment_size>
        <port_queue_capacity>4096</port_queue_capacity>
      </transport_descriptor>
      <transport_descriptor>
        <transport_id>drivable_udp</transport_id>
        <type>UDPv4</type>
        <receiveBufferSize>8388608</receiveBufferSize>
        <sendBufferSize>8388608</sendBufferSize>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="drivable" is_default_profile="true">
      <rtps>
        <userTransports>
          <transport_id>drivable_shm</transport_id>
          <transport_id>drivable_udp</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
      </rtps>
    </participant>
    <!-- READERS: a data_reader profile per large input topic, made at start -->
  </profiles>
</dds>
