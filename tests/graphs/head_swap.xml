<!-- One graph, two heads: --arg hal=sim (rendered) or --arg hal=real (cameras and GPIO board). -->
<graph name="head_swap">
  <arg name="hal" default="sim" doc="sim or real"/>
  <arg name="motors" default="gpio" doc="real head: gpio, or none for cameras only"/>
  <arg name="data" default="/usr/share/doc/opencv-doc/examples/data"/>
  <process name="head">
    <component name="head" plugin="sim_head" if="$(arg hal)==sim">
      <param name="scenario" value="$(dir)/../../hal/sim/scenarios/static.xml"/>
      <input port="command" topic="fovea/head/joint_command"/>
      <output port="stereo" topic="fovea/head/stereo"/>
      <output port="joint_state" topic="fovea/head/joint_state"/>
    </component>
    <component name="head" plugin="real_head" if="$(arg hal)==real">
      <param name="left" value="glob:$(arg data)/left0*.jpg"/>
      <param name="right" value="glob:$(arg data)/right0*.jpg"/>
      <param name="motors" value="$(arg motors)"/>
      <input port="command" topic="fovea/head/joint_command"/>
      <output port="stereo" topic="fovea/head/stereo"/>
      <output port="joint_state" topic="fovea/head/joint_state"/>
    </component>
  </process>
  <process name="vision">
    <component name="sink" plugin="test_image_sink">
      <param name="check" value="false"/>
      <input port="stereo" topic="fovea/head/stereo"/>
    </component>
    <component name="commander" plugin="test_head_commander">
      <param name="pan_deg" value="3"/>
      <input port="stereo" topic="fovea/head/stereo"/>
      <input port="joint_state" topic="fovea/head/joint_state"/>
      <output port="command" topic="fovea/head/joint_command"/>
    </component>
  </process>
</graph>
