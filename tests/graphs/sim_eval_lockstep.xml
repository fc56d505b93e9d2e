<!-- The simulated head in lockstep, a controller commanding fixed angles, and the evaluator. -->
<graph name="sim_eval_lockstep">
  <arg name="scenario" default="$(dir)/../../hal/sim/scenarios/static.xml"/>
  <arg name="vergence_deg" default="0"/>
  <arg name="tilt_deg" default="0"/>
  <arg name="blend_every_s" default="1"/>
  <arg name="evaluator" default="evaluator" doc="plug-in reading the ground truth"/>
  <clock source="topic" topic="fovea/clock"/>
  <process name="head">
    <component name="head" plugin="sim_head">
      <param name="scenario" value="$(arg scenario)"/>
      <param name="clock" value="lockstep"/>
      <input port="command" topic="fovea/head/joint_command"/>
      <output port="stereo" topic="fovea/head/stereo"/>
      <output port="joint_state" topic="fovea/head/joint_state"/>
      <output port="ground_truth" topic="fovea/sim/ground_truth"/>
      <output port="clock" topic="fovea/clock"/>
    </component>
  </process>
  <process name="control">
    <component name="commander" plugin="test_head_commander">
      <param name="vergence_deg" value="$(arg vergence_deg)"/>
      <param name="tilt_deg" value="$(arg tilt_deg)"/>
      <input port="stereo" topic="fovea/head/stereo"/>
      <input port="joint_state" topic="fovea/head/joint_state"/>
      <output port="command" topic="fovea/head/joint_command"/>
    </component>
    <component name="evaluator" plugin="$(arg evaluator)">
      <param name="blend_every_s" value="$(arg blend_every_s)" if="$(arg evaluator)==evaluator"/>
      <input port="ground_truth" topic="fovea/sim/ground_truth"/>
      <input port="joint_state" topic="fovea/head/joint_state" if="$(arg evaluator)==evaluator"/>
      <input port="stereo" topic="fovea/head/stereo" if="$(arg evaluator)==evaluator"/>
    </component>
  </process>
</graph>
