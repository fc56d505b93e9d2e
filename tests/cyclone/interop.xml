<!-- The part of config/sim_tracking.xml a second DDS vendor talks to (tests/cyclone): the simulated
     head and the disparity estimate, and no controller: the head's joint commands come from the
     Cyclone DDS program. Same topics as sim_tracking.xml (fovea/head/joint_state,
     fovea/vision/disparity, fovea/head/joint_command), on the system clock (realtime).
     On loopback only, with the loopback participant profile: UDPv4 on 127.0.0.1 with an initial
     peer there (Fast DDS advertises no loopback locator by default, docs/monitoring.md). -->
<graph name="cyclone_interop">
  <arg name="scenario" default="$(dir)/static_long.xml"/>
  <dds profiles="../../config/dds/profiles.xml" participant="loopback"/>
  <process name="head">
    <component name="head" plugin="sim_head">
      <param name="scenario" value="$(arg scenario)"/>
      <param name="clock" value="realtime"/>
      <param name="start_fixated" value="true"/>
      <!-- Nothing answers frames in fovea itself: start the scenario at once. -->
      <param name="warmup_frames" value="0"/>
      <param name="noise_sigma" value="1"/>
      <input port="command" topic="fovea/head/joint_command" external="true"/>
      <output port="stereo" topic="fovea/head/stereo"/>
      <output port="joint_state" topic="fovea/head/joint_state"/>
    </component>
  </process>
  <process name="vision">
    <component name="retina" plugin="logpolar">
      <input port="stereo" topic="fovea/head/stereo"/>
      <output port="logpolar" topic="fovea/vision/logpolar"/>
    </component>
    <component name="disparity" plugin="disparity">
      <param name="min_disparity_px" value="-200"/>
      <param name="max_disparity_px" value="200"/>
      <param name="refine_radius_px" value="4"/>
      <param name="eccentricity_sigma_px" value="20"/>
      <input port="logpolar" topic="fovea/vision/logpolar"/>
      <output port="disparity" topic="fovea/vision/disparity"/>
    </component>
  </process>
</graph>
