<?xml version="1.0" encoding="UTF-8" ?>
<!-- The Fast DDS participant profile of the ANAT processes on any discovery range but
     LOCALHOST (anat_ros_util.discovery). One change from Fast DDS's defaults: each
     participant announces itself every 0.25 s instead of every 3 s, so a node that starts
     (or restarts) into a running graph hears it within one announcement even when it
     missed the first answers. The lease stays Fast DDS's 20 s. Why: docs/design.md,
     "Discovery and restarts". -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="anat_participant" is_default_profile="true">
    <rtps>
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
