<?xml version="1.0" encoding="UTF-8"?>
<!--
  buvc: Cyclone DDS configuration TEMPLATE for a team of real robots on a Wi-Fi network
  where multicast is unavailable or unreliable (most access points drop or rate-limit it,
  and multicast on Wi-Fi is sent at the lowest bit rate).

  Copy this file, edit it, and pass its path: `DdsTransport(config="my-robots.xml")`.
  `DdsTransport(config="robots")` loads this template unchanged, which only works if your
  network uses exactly the placeholder addresses below. ROS 2 nodes that should see the
  buvc topics use the same file through `export CYCLONEDDS_URI=file:///path/my-robots.xml`.

  What to edit:
  1. <NetworkInterface>: the robot's Wi-Fi interface. A name ("wlan0", "wlp2s0") or the
     machine's own address on that network. "autodetermine" picks the first non-loopback
     interface, which is wrong on machines with several (Ethernet + Wi-Fi, Docker bridges).
  2. <Peers>: ONE <Peer> PER MACHINE in the team (the operator's laptop running the world
     and every robot), by IP address or resolvable host name. Without multicast a machine
     only discovers the peers it is told about; listing a machine's own address is harmless,
     so the same file can be installed on every robot. The 192.168.50.x addresses are
     placeholders (a typical dedicated router subnet); give your robots static addresses
     or DHCP reservations so this list stays valid.
  3. <MaxAutoParticipantIndex>: the most DDS processes one machine runs in this domain
     minus one (a robot typically runs 1 buvc agent + a few ROS 2 nodes). Unicast discovery
     sends a packet to every (peer, index) pair, so keep it small on Wi-Fi.
  4. Pick a ROS_DOMAIN_ID / domain id (0..231) not used by anybody else on the network.

  Everything outside the team's peer list is never contacted; traffic goes only to the
  listed addresses.
-->
<CycloneDDS xmlns="https://cdds.io/config"
            xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
            xsi:schemaLocation="https://cdds.io/config https://raw.githubusercontent.com/eclipse-cyclonedds/cyclonedds/master/etc/cyclonedds.xsd">
  <Domain id="any">
    <General>
      <Interfaces>
        <!-- EDIT: the Wi-Fi interface of this machine -->
        <NetworkInterface name="wlan0"/>
      </Interfaces>
      <!-- No multicast at all: discovery and data are unicast to the peers below. -->
      <AllowMulticast>false</AllowMulticast>
      <!-- Wi-Fi MTU is 1500; stay below it so a sample is never fragmented at IP level. -->
      <MaxMessageSize>1400B</MaxMessageSize>
    </General>
    <Discovery>
      <ParticipantIndex>auto</ParticipantIndex>
      <!-- EDIT: processes per machine in this domain, minus one -->
      <MaxAutoParticipantIndex>9</MaxAutoParticipantIndex>
      <Peers>
        <!-- EDIT: one line per machine of the team (operator laptop and robots) -->
        <Peer address="192.168.50.10"/>  <!-- operator laptop: world process -->
        <Peer address="192.168.50.101"/> <!-- robot 0 -->
        <Peer address="192.168.50.102"/> <!-- robot 1 -->
        <Peer address="192.168.50.103"/> <!-- robot 2 -->
      </Peers>
      <!-- Announce every 2 s (default 30 s) so a robot that rebooted or came back into
           range is rediscovered quickly; the cost is a few small packets per peer. -->
      <SPDPInterval>2s</SPDPInterval>
      <!-- A peer silent for this long is declared gone (its readers and writers unmatch;
           discovery resumes when it is heard again). 10 s is Cyclone's default, written
           out to be tuned: shorter notices a dead robot sooner, but a Wi-Fi blip longer
           than the lease then costs a rediscovery. Keep it well above SPDPInterval.
           A buvc world announces a shorter lease of its own (3 s, a participant QoS:
           buvc.comms.dds.WORLD_LEASE); its agents exit when it has been unmatched for
           their world grace (buvc agent option, 1.5 s): raise it on the robots to ride out
           longer Wi-Fi outages. -->
      <LeaseDuration>10s</LeaseDuration>
    </Discovery>
  </Domain>
</CycloneDDS>
