<!-- The simulated head in lockstep with one controller that answers every frame. -->
<graph name="sim_head_lockstep">
  <arg name="scenario" default="$(dir)/../../hal/sim/scenarios/static.xml"/>
  <arg name="pan_deg" default="5"/>
  <arg name="seed" default="1"/>
  <arg name="k1" default="0" doc="radial distortion of both eyes"/>
  <arg name="camera_latency_ms" default="40"/>
  <arg name="camera_jitter_ms" default="5"/>
  <arg name="camera_drop_rate" default="0.01"/>
  <clock source="topic" topic="fovea/clock"/>
  <process name="head">
    <component name="head" plugin="sim_head">
      <param name="scenario" value="$(arg scenario)"/>
      <param name="clock" value="lockstep"/>
      <param name="noise_sigma" value="2"/>
      <param name="seed" value="$(arg seed)"/>
      <param name="distortion_k1" value="$(arg k1)"/>
      <param name="camera_latency_ms" value="$(arg camera_latency_ms)"/>
      <param name="camera_jitter_ms" value="$(arg camera_jitter_ms)"/>
      <param name="camera_drop_rate" value="$(arg camera_drop_rate)"/>
      <input port="command" topic="fovea/head/joint_command"/>
      <output port="stereo" topic="fovea/head/stereo"/>
      <output port="joint_state" topic="fovea/head/joint_state"/>
      <output port="ground_truth" topic="fovea/sim/ground_truth"/>
      <output port="clock" topic="fovea/clock"/>
    </component>
  </process>
  <process name="control">
    <component name="commander" plugin="test_head_commander">
      <param name="pan_deg" value="$(arg pan_deg)"/>
      <param name="vergence_deg" value="4"/>
      <input port="stereo" topic="fovea/head/stereo"/>
      <input port="joint_state" topic="fovea/head/joint_state"/>
      <output port="command" topic="fovea/head/joint_command"/>
    </component>
  </process>
</graph>
