<?xml version="1.0" encoding="UTF-8"?>
<!-- quadnav loopback-only Cyclone DDS configuration: the default for tests, benchmarks and the
     demo. Nothing leaves 127.0.0.1; lo has no MULTICAST flag, so Cyclone turns multicast off
     and finds peers on this host by unicast. -->
<CycloneDDS xmlns="https://cdds.io/config">
  <Domain id="any">
    <General>
      <Interfaces>
        <NetworkInterface address="127.0.0.1"/>
      </Interfaces>
      <AllowMulticast>false</AllowMulticast>
    </General>
    <Discovery>
      <ParticipantIndex>auto</ParticipantIndex>
      <MaxAutoParticipantIndex>60</MaxAutoParticipantIndex>
      <Peers>
        <Peer address="127.0.0.1"/>
      </Peers>
    </Discovery>
    <Internal>
      <Watermarks>
        <WhcHigh>500kB</WhcHigh>
      </Watermarks>
    </Internal>
  </Domain>
</CycloneDDS>
