<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS default participant profile for tests under qemu-user: UDPv4 only. Fast DDS's shared-
     memory transport (Boost.Interprocess) aborts on an alignment assertion when run under
     qemu-aarch64, so tests/run.sh points FASTRTPS_DEFAULT_PROFILES_FILE here for cross runs. -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
    <transport_descriptors>
        <transport_descriptor>
            <transport_id>svla_udp</transport_id>
            <type>UDPv4</type>
        </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="svla_udp_only" is_default_profile="true">
        <rtps>
            <userTransports>
                <transport_id>svla_udp</transport_id>
            </userTransports>
            <useBuiltinTransports>false</useBuiltinTransports>
        </rtps>
    </participant>
</profiles>
