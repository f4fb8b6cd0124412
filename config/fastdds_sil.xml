<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS participant profile for quad_rbf_ipid SIL runs (quadsil sets it through
  FASTRTPS_DEFAULT_PROFILES_FILE unless you set that variable yourself; the launch file too).
  The plant, controller and recorder executables replace it in their own process by the profile of
  quad_rbf_ipid/dds_transport.py: the same lease, UDP only (doc/scheduling.md says why).

  Why: a process killed without a goodbye (SIGKILL, crash, OOM) stays "alive" to its peers
  until its participant lease expires, 20 s by default.  Measured here (quadsil faults, recorder
  SIGKILL in a realtime run): from ~2.5 s after the kill until the 20 s lease expired, the plant's
  and the controller's publishes to the dead recorder blocked for 2.0 s at a time, freezing the
  1 kHz loop (realtime rate 585 Hz over a 20 s run).  With a 2 s lease, announced every 0.5 s,
  the dead reader is dropped before that starts: no stall (max period 19 ms, once).
  Announcing every 0.25 s instead broke /clock delivery to a participant without this profile
  (e.g. a shell's own node) in 4 of 7 runs of test_bag_e2e; 0.5 s: 8 of 8 fine.
  The lease alone left 1 stall of 2.0 s in 12-36 runs with a core busy, from the dead recorder's
  shared-memory port: the recorder now has its own profile, config/fastdds_recorder.xml.
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <participant profile_name="quad_rbf_ipid_sil" is_default_profile="true">
      <rtps>
        <builtin>
          <discovery_config>
            <leaseDuration><sec>2</sec><nanosec>0</nanosec></leaseDuration>
            <leaseAnnouncement><sec>0</sec><nanosec>500000000</nanosec></leaseAnnouncement>
          </discovery_config>
        </builtin>
      </rtps>
    </participant>
  </profiles>
</dds>
