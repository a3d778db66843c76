<?xml version="1.0" encoding="UTF-8"?>
<!-- Loopback, tuned for MB-sized samples (map snapshots, full resyncs):
     fragment size near 64 kB and 8 MiB socket buffers (docs/dds.md). Pair it
     with reliability max_blocking_time of seconds (the map QoS do). -->
<CycloneDDS xmlns="https://cdds.io/config">
  <Domain id="any">
    <General>
      <Interfaces><NetworkInterface name="lo"/></Interfaces>
      <AllowMulticast>false</AllowMulticast>
      <MaxMessageSize>65500B</MaxMessageSize>
      <FragmentSize>65000B</FragmentSize>
    </General>
    <Discovery>
      <ParticipantIndex>auto</ParticipantIndex>
      <MaxAutoParticipantIndex>64</MaxAutoParticipantIndex>
      <Peers><Peer address="127.0.0.1"/></Peers>
    </Discovery>
    <Internal>
      <SocketReceiveBufferSize min="default" max="8MiB"/>
      <SocketSendBufferSize min="default" max="8MiB"/>
    </Internal>
  </Domain>
</CycloneDDS>
