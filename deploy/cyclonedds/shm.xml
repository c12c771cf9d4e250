<?xml version="1.0" encoding="UTF-8"?>
<!-- quadnav shared memory, added to another configuration (--dds-config shm is loopback.xml
     with this): samples of fixed-size types between processes on one host go through iceoryx
     shared memory instead of UDP. Needs iceoryx's RouDi daemon (`iox-roudi`, apt package
     iceoryx) running before any process starts; quadnav refuses the configuration when it is
     not. Elsewhere: CYCLONEDDS_URI=file:///path/lan.xml,file:///path/shm.xml -->
<CycloneDDS xmlns="https://cdds.io/config">
  <Domain id="any">
    <SharedMemory>
      <Enable>true</Enable>
      <LogLevel>warn</LogLevel>
    </SharedMemory>
  </Domain>
</CycloneDDS>
