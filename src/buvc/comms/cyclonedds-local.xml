<?xml version="1.0" encoding="UTF-8"?>
<!--
  buvc: Cyclone DDS configuration for runs confined to ONE machine (loopback only).

  Used by `DdsTransport(config="local")` (the default), the tests and the latency
  benchmark. It is passed to Cyclone through `cyclonedds.domain.Domain(id, config)`, so it
  applies only to the process that creates the transport: it is not exported through the
  CYCLONEDDS_URI environment variable and does not leak into child processes.

  - Traffic uses the loopback interface only (127.0.0.1): nothing is sent on the LAN.
  - Multicast is off. The loopback interface often has no MULTICAST flag (Linux `lo`
    usually does not), so discovery is unicast: every process sends its participant
    announcements (SPDP) to the peer 127.0.0.1 on the well-known ports of participant
    indices 0..MaxAutoParticipantIndex (RTPS port mapping: 7400 + 250*domain + 10 + 2*index).
  - ParticipantIndex "auto": each process takes the first free index, so at most
    MaxAutoParticipantIndex + 1 processes per domain can run on this machine (120 here:
    a world and up to 119 agents: a local buvc swarm refuses more, and every
    extra tool on the domain takes one index). 119 is the largest index whose ports
    (10 + 2*119 + 1 = 249) stay inside the domain's block of 250 ports.
  - Domain ids up to 231 keep every port below 65536 with these settings.
  - Leases: Cyclone's default of 10 s (Discovery/LeaseDuration), but a buvc world
    announces 3 s (a participant QoS, buvc.comms.dds.WORLD_LEASE), so that its agents
    notice within seconds that it was killed. Only the world: a short lease for every
    participant would multiply the discovery traffic of a 100-agent swarm (each
    participant announces itself to every other every 0.8 lease).
  - SPDPInterval 1 s (Cyclone's default is 30 s): a participant announcement lost while
    100 processes start (a full socket buffer) is sent again a second later, not half a
    minute later. Measured with 100 participants on two cores: with the default, 20 to
    65 s after start only a third had matched every other participant's endpoints and
    some pairs had not even after 65 s; with 1 s, all had within 20 s.
-->
<CycloneDDS xmlns="https://cdds.io/config"
            xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
            xsi:schemaLocation="https://cdds.io/config https://raw.githubusercontent.com/eclipse-cyclonedds/cyclonedds/master/etc/cyclonedds.xsd">
  <Domain id="any">
    <General>
      <Interfaces>
        <NetworkInterface address="127.0.0.1"/>
      </Interfaces>
      <AllowMulticast>false</AllowMulticast>
    </General>
    <Discovery>
      <ParticipantIndex>auto</ParticipantIndex>
      <MaxAutoParticipantIndex>119</MaxAutoParticipantIndex>
      <SPDPInterval>1s</SPDPInterval>
      <Peers>
        <Peer address="127.0.0.1"/>
      </Peers>
    </Discovery>
  </Domain>
</CycloneDDS>
