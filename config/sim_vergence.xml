<!-- Vergence on the simulated head (report section 3): log-polar retina, disparity channels and the
     P/PI vergence controller; the evaluator scores it against ground truth.
       fovea run config/sim_vergence.xml --arg clock=lockstep --report out/vergence/report.json -->
<graph name="sim_vergence">
  <arg name="hal" default="sim" doc="sim or real"/>
  <arg name="clock" default="realtime" doc="realtime or lockstep"/>
  <arg name="scenario" default="$(dir)/../hal/sim/scenarios/depth_step.xml"/>
  <arg name="method" default="ncc" doc="disparity method: ncc, ssd1 or ssd3"/>
  <arg name="seed" default="1"/>
  <arg name="camera_latency_ms" default="40" doc="simulated camera: exposure to delivery (hal/README.md)"/>
  <arg name="camera_jitter_ms" default="5" doc="simulated camera: std-dev of that delay"/>
  <arg name="camera_drop_rate" default="0.01" doc="simulated camera: fraction of frames lost"/>
  <arg name="start_fixated" default="true" doc="simulated head: start fixating the target (else at the scenario's head pose)"/>
  <arg name="security" default="" doc="DDS Security: a folder made by scripts/make-certs; each process authenticates as DIR/PROCESS (DIR/graph in one OS process); empty: off"/>
  <!-- In an included file (bench/graphs/vision.xml) security is empty and this is skipped: the
       including graph declares its own. -->
  <dds security="$(arg security)" if="$(arg security)!="/>
  <clock source="topic" topic="fovea/clock" if="$(arg clock)==lockstep"/>
  <process name="head">
    <component name="head" plugin="sim_head" if="$(arg hal)==sim">
      <param name="scenario" value="$(arg scenario)"/>
      <param name="clock" value="$(arg clock)"/>
      <param name="answers" value="1"/>
      <param name="seed" value="$(arg seed)"/>
      <param name="noise_sigma" value="1"/>
      <param name="start_fixated" value="$(arg start_fixated)"/>
      <param name="camera_latency_ms" value="$(arg camera_latency_ms)"/>
      <param name="camera_jitter_ms" value="$(arg camera_jitter_ms)"/>
      <param name="camera_drop_rate" value="$(arg camera_drop_rate)"/>
      <input port="command" topic="fovea/head/joint_command"/>
      <output port="stereo" topic="fovea/head/stereo"/>
      <output port="joint_state" topic="fovea/head/joint_state"/>
      <output port="ground_truth" topic="fovea/sim/ground_truth"/>
      <output port="clock" topic="fovea/clock"/>
    </component>
    <component name="head" plugin="real_head" if="$(arg hal)==real">
      <param name="left" value="v4l2:0"/>
      <param name="right" value="v4l2:1"/>
      <input port="command" topic="fovea/head/joint_command"/>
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
      <param name="method" value="$(arg method)"/>
      <!-- A step from 1 m to 0.5 m asks for 15 degrees more vergence: about 140 px of disparity. -->
      <param name="min_disparity_px" value="-200"/>
      <param name="max_disparity_px" value="200"/>
      <param name="refine_radius_px" value="4"/>
      <param name="eccentricity_sigma_px" value="20"/>
      <input port="logpolar" topic="fovea/vision/logpolar"/>
      <output port="disparity" topic="fovea/vision/disparity"/>
    </component>
    <component name="vergence" plugin="vergence">
      <!-- 11/s settles the 1 m to 0.5 m step in 0.3 s without overshoot at 30 Hz (7/s: 0.53 s). -->
      <param name="kp_per_s" value="11"/>
      <input port="disparity" topic="fovea/vision/disparity"/>
      <input port="joint_state" topic="fovea/head/joint_state"/>
      <output port="command" topic="fovea/head/joint_command"/>
    </component>
    <component name="evaluator" plugin="evaluator" if="$(arg hal)==sim">
      <param name="blend_every_s" value="0.25"/>
      <input port="ground_truth" topic="fovea/sim/ground_truth"/>
      <input port="joint_state" topic="fovea/head/joint_state"/>
      <input port="stereo" topic="fovea/head/stereo"/>
    </component>
  </process>
</graph>
