<?xml version="1.0" encoding="UTF-8" ?>
<!--
  cabrig's default Fast DDS profile (Fast DDS 2.14, schema fastRTPS_profiles.xsd): every
  participant talks over shared memory and over UDPv4 on 127.0.0.1 only. The builtin transports
  (UDPv4 on every interface + SHM) are off, so no socket binds 0.0.0.0 or an external address,
  neither for discovery (metatraffic) nor for user data.

  Used by default through FASTRTPS_DEFAULT_PROFILES_FILE (scripts/env.sh, the node runner and
  the tests set it when the user has set no profile of their own); CABRIG_DDS_PROFILE=none turns
  it off, e.g. to spread nodes over machines (README, "Several machines").
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>cabrig_shm</transport_id>
        <type>SHM</type>
      </transport_descriptor>
      <transport_descriptor>
        <transport_id>cabrig_udp_loopback</transport_id>
        <type>UDPv4</type>
        <interfaceWhiteList>
          <address>127.0.0.1</address>
        </interfaceWhiteList>
        <!-- participants per domain on this machine reachable by discovery (as rmw_fastrtps's
             LOCALHOST range: 32) -->
        <maxInitialPeersRange>32</maxInitialPeersRange>
      </transport_descriptor>
    </transport_descriptors>

    <participant profile_name="cabrig_loopback" is_default_profile="true">
      <rtps>
        <userTransports>
          <transport_id>cabrig_shm</transport_id>
          <transport_id>cabrig_udp_loopback</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
        <builtin>
          <!-- start-up (issue 15): a new participant announces itself 40 times every 50 ms
               (instead of 5 times every 100 ms), then every second (instead of 3 s), so that
               nodes started a second or two apart (imports) discover each other at once on
               loopback, not at the next announcement 3 s later -->
          <discovery_config>
            <initialAnnouncements>
              <count>40</count>
              <period>
                <nanosec>50000000</nanosec>
              </period>
            </initialAnnouncements>
            <leaseAnnouncement>
              <sec>1</sec>
            </leaseAnnouncement>
          </discovery_config>
          <!-- discovery: unicast on 127.0.0.1 only, no multicast (an explicit unicast list keeps
               Fast DDS from adding its default multicast locator 239.255.0.1) -->
          <metatrafficUnicastLocatorList>
            <locator>
              <udpv4>
                <address>127.0.0.1</address>
              </udpv4>
            </locator>
          </metatrafficUnicastLocatorList>
          <!-- announce to every participant port of this domain on 127.0.0.1 (no port given:
               Fast DDS tries maxInitialPeersRange participant ports) -->
          <initialPeersList>
            <locator>
              <udpv4>
                <address>127.0.0.1</address>
              </udpv4>
            </locator>
          </initialPeersList>
        </builtin>
      </rtps>
    </participant>
  </profiles>
</dds>
