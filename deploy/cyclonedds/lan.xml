<?xml version="1.0" encoding="UTF-8"?>
<!-- quadnav multi-host Cyclone DDS configuration: the robot's computers (Jetson TX2 running
     perception_service, Upboard running controller_service) and simulation hosts on one wired
     LAN. Set QUADNAV_DDS_INTERFACE to the name of the interface facing the robot's network
     (enp1s0, eth0, ...; deploy/systemd/install writes it); Cyclone expands ${...} from the
     environment. To choose it by address instead, write address="192.0.2.2" in place of name.
     Discovery uses multicast on that interface. A switch that drops multicast (IGMP snooping
     without a querier) can keep a restarted service from being found: list the computers'
     fixed addresses under <Peers> (below), which works beside multicast, or alone with
     AllowMulticast false. -->
<CycloneDDS xmlns="https://cdds.io/config">
  <Domain id="any">
    <General>
      <Interfaces>
        <NetworkInterface name="${QUADNAV_DDS_INTERFACE:-eth0}" multicast="default"/>
      </Interfaces>
      <AllowMulticast>spdp</AllowMulticast>
      <MaxMessageSize>65500B</MaxMessageSize>
    </General>
    <Discovery>
      <!-- the robot's computers by address, for unicast discovery:
      <Peers>
        <Peer address="192.0.2.10"/>
        <Peer address="192.0.2.11"/>
      </Peers>
      -->
      <ParticipantIndex>auto</ParticipantIndex>
      <MaxAutoParticipantIndex>60</MaxAutoParticipantIndex>
    </Discovery>
    <Internal>
      <Watermarks>
        <WhcHigh>500kB</WhcHigh>
      </Watermarks>
    </Internal>
  </Domain>
</CycloneDDS>
