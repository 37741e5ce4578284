<?xml version="1.0" encoding="UTF-8" ?>
<!-- The Fast DDS participant profile of the ANAT processes with
     ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST (anat_ros_util.discovery). Two changes from
     Fast DDS's defaults:
     - each participant announces itself every 0.25 s instead of every 3 s (as
       fastdds_profile.xml);
     - topic data goes over UDP on the loopback interface, not shared memory: a process
       killed with SIGKILL leaves its shared-memory port behind, the node started after
       it takes the same port number and replaces the port, and the others write into the
       orphaned one for 1-3 s, until Fast DDS finds it dead.
     Discovery stays as the RMW sets it for LOCALHOST. Why: docs/design.md, "Discovery
     and restarts". -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="anat_participant_localhost" is_default_profile="true">
    <rtps>
      <defaultUnicastLocatorList>
        <locator>
          <udpv4>
            <address>127.0.0.1</address>
          </udpv4>
        </locator>
      </defaultUnicastLocatorList>
      <builtin>
        <discovery_config>
          <leaseAnnouncement>
            <sec>0</sec>
            <nanosec>250000000</nanosec>
          </leaseAnnouncement>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
</profiles>
