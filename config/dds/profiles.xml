<?xml version="1.0" encoding="UTF-8"?>
<!-- Fast DDS profiles a graph may name: <dds profiles="dds/profiles.xml" participant="..."/> and
     qos="..." on <input>/<output>. Participant profiles are where transports and DDS Security go. -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <!-- Loopback only: a graph that must not be seen from the network (and the setting that lets
         Cyclone DDS tools on the same host talk to fovea, see docs/monitoring.md). -->
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>loopback_udp</transport_id>
        <type>UDPv4</type>
        <sendBufferSize>4194304</sendBufferSize>
        <receiveBufferSize>4194304</receiveBufferSize>
        <interfaceWhiteList>
          <address>127.0.0.1</address>
        </interfaceWhiteList>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="loopback">
      <rtps>
        <userTransports>
          <transport_id>loopback_udp</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
        <builtin>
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

    <!-- Images over a lossy network: newest frame wins, nothing is retransmitted. -->
    <data_writer profile_name="image_best_effort">
      <qos>
        <reliability><kind>BEST_EFFORT</kind></reliability>
      </qos>
      <topic>
        <historyQos><kind>KEEP_LAST</kind><depth>2</depth></historyQos>
      </topic>
    </data_writer>
    <data_reader profile_name="image_best_effort">
      <qos>
        <reliability><kind>BEST_EFFORT</kind></reliability>
      </qos>
      <topic>
        <historyQos><kind>KEEP_LAST</kind><depth>2</depth></historyQos>
      </topic>
    </data_reader>
  </profiles>
</dds>
