<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS (2.14, ROS 2 Jazzy) profile for tests, benchmarks and demos: DDS listens on 127.0.0.1 only.
  Applied through FASTRTPS_DEFAULT_PROFILES_FILE (env.sh, enforce_loopback_environment()), together with
  ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST. On the robot: README, "DDS: loopback here, the robot's
  network on purpose".
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>udp_loopback</transport_id>
      <type>UDPv4</type>
      <!-- Without an allowlist every listening socket binds 0.0.0.0 and the locators announce every
           interface address; with it they bind and announce 127.0.0.1 only. -->
      <interfaces>
        <allowlist>
          <interface name="127.0.0.1"/>
        </allowlist>
      </interfaces>
      <!-- Discovery is sent to 127.0.0.1 on the well-known ports of this many participant ids (one
           per ROS process in the domain); 32, as rmw_fastrtps's own LOCALHOST transport. -->
      <maxInitialPeersRange>32</maxInitialPeersRange>
    </transport_descriptor>
  </transport_descriptors>

  <participant profile_name="loopback_only" is_default_profile="true">
    <rtps>
      <!-- The builtin UDPv4 transport has no allowlist: off. With ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
           rmw_fastrtps appends shared memory (the data path between local processes; a second SHM
           descriptor here would double it) and a UDPv4 transport of its own, without an allowlist.
           Listed first, this one binds the DDS ports on 127.0.0.1, so the rmw's cannot bind them on
           0.0.0.0; only its send sockets stay there (README). -->
      <useBuiltinTransports>false</useBuiltinTransports>
      <userTransports>
        <transport_id>udp_loopback</transport_id>
      </userTransports>
    </rtps>
  </participant>

  <!-- Every service's (and action's) response writer: rmw_fastrtps reads this profile and waits up
       to max_blocking_time for the client's response reader to be discovered before it answers.
       At its default (100 ms) a server that has not yet discovered a client that already found it
       drops the answer ("failed to send response (timeout): client will not receive response"):
       an action goal lost so on the CI machine, its client waiting 15 s for the acceptance. -->
  <data_writer profile_name="service">
    <qos>
      <reliability>
        <max_blocking_time>
          <sec>2</sec>
        </max_blocking_time>
      </reliability>
    </qos>
  </data_writer>
</profiles>
