<?xml version="1.0" encoding="UTF-8"?>
<!-- Loopback only: unicast to 127.0.0.1, no multicast (docs/dds.md). Used by
     the demo, every test and CI. Room for 64 DDS processes on one host
     (one participant index each without multicast). -->
<CycloneDDS xmlns="https://cdds.io/config">
  <Domain id="any">
    <General>
      <Interfaces><NetworkInterface name="lo"/></Interfaces>
      <AllowMulticast>false</AllowMulticast>
      <MaxMessageSize>65500B</MaxMessageSize>
    </General>
    <Discovery>
      <ParticipantIndex>auto</ParticipantIndex>
      <MaxAutoParticipantIndex>64</MaxAutoParticipantIndex>
      <Peers><Peer address="127.0.0.1"/></Peers>
    </Discovery>
    <Internal>
      <SocketReceiveBufferSize min="default" max="4MiB"/>
    </Internal>
  </Domain>
</CycloneDDS>
