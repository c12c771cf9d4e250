<?xml version="1.0" encoding="UTF-8"?>
<!-- quadnav multi-host Cyclone DDS configuration: the robot's computers (Jetson TX2 running
     perception_service, Upboard running controller_service) and simulation hosts on one wired
     LAN. Set QUADNAV_DDS_INTERFACE to the interface facing the robot's network (for example
     eth0 or the address of that interface); Cyclone expands ${...} from the environment.
     Discovery uses multicast on that interface; where the switch blocks multicast, list the
     peers' addresses under <Peers> and set AllowMulticast to false. -->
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
