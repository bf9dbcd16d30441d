<?xml version="1.0" encoding="UTF-8"?>
<!-- slip_biped's Fast DDS participant profile (slip_msgs_py/discovery.py; docs/runtime.md#discovery).
     A participant announces itself every 0.5 s instead of Fast DDS's 3 s. Node processes that start
     together were otherwise often found only at their first periodic announcement: a bring-up's
     simulator service 3.6 s after start in 3 of 5 runs, 0.9-1.4 s with this profile. Used only where
     neither FASTRTPS_DEFAULT_PROFILES_FILE nor FASTDDS_DEFAULT_PROFILES_FILE is set. -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <participant profile_name="slip_biped_discovery" is_default_profile="true">
      <rtps>
        <builtin>
          <discovery_config>
            <leaseAnnouncement>
              <sec>0</sec>
              <nanosec>500000000</nanosec>
            </leaseAnnouncement>
          </discovery_config>
        </builtin>
      </rtps>
    </participant>
  </profiles>
</dds>
