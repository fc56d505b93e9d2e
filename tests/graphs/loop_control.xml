<!-- The control components of issue 5 in lockstep with test_logpolar_head (sim_head's renders as
     log-polar maps plus a synthetic disparity): zdf -> centroid -> lowpass -> tracker, optical_flow
     -> tracker, disparity -> vergence. `answers` must count the controllers that run. -->
<graph name="loop_control">
  <arg name="scenario"/>
  <arg name="answers" default="0"/>
  <arg name="tracker" default="false"/>
  <arg name="vergence" default="false"/>
  <arg name="pan_deg" default="0"/>
  <arg name="tilt_deg" default="0"/>
  <arg name="vergence_deg" default="0"/>
  <arg name="vergence_rate_window_s" default="0"/>
  <arg name="encoding" default="bgr8"/>
  <clock source="topic" topic="fovea/clock"/>
  <process name="head">
    <component name="head" plugin="test_logpolar_head">
      <param name="scenario" value="$(arg scenario)"/>
      <param name="answers" value="$(arg answers)"/>
      <param name="encoding" value="$(arg encoding)"/>
      <param name="pan_deg" value="$(arg pan_deg)"/>
      <param name="tilt_deg" value="$(arg tilt_deg)"/>
      <param name="vergence_deg" value="$(arg vergence_deg)"/>
      <input port="command" topic="fovea/head/joint_command" external="true"/>
      <input port="mask" topic="fovea/vision/zdf_mask"/>
      <input port="target" topic="fovea/vision/target"/>
      <output port="logpolar" topic="fovea/vision/logpolar"/>
      <output port="joint_state" topic="fovea/head/joint_state"/>
      <output port="disparity" topic="fovea/vision/disparity"/>
      <output port="clock" topic="fovea/clock"/>
    </component>
  </process>
  <process name="vision">
    <component name="zdf" plugin="zdf">
      <param name="min_neighbours" value="1"/>
      <input port="logpolar" topic="fovea/vision/logpolar"/>
      <output port="mask" topic="fovea/vision/zdf_mask"/>
    </component>
    <component name="centroid" plugin="centroid">
      <input port="mask" topic="fovea/vision/zdf_mask"/>
      <output port="target" topic="fovea/vision/target"/>
    </component>
    <component name="lowpass" plugin="lowpass">
      <param name="time_constant_s" value="0.03"/>
      <input port="target" topic="fovea/vision/target"/>
      <output port="filtered" topic="fovea/vision/target_filtered"/>
    </component>
    <component name="flow" plugin="optical_flow">
      <input port="logpolar" topic="fovea/vision/logpolar"/>
      <input port="mask" topic="fovea/vision/zdf_mask"/>
      <output port="velocity" topic="fovea/vision/target_velocity"/>
    </component>
  </process>
  <process name="control">
    <component name="tracker" plugin="tracker" if="$(arg tracker)">
      <input port="target" topic="fovea/vision/target_filtered"/>
      <input port="velocity" topic="fovea/vision/target_velocity"/>
      <input port="joint_state" topic="fovea/head/joint_state"/>
      <output port="command" topic="fovea/head/joint_command"/>
    </component>
    <component name="vergence" plugin="vergence" if="$(arg vergence)">
      <param name="rate_window_s" value="$(arg vergence_rate_window_s)"/>
      <input port="disparity" topic="fovea/vision/disparity"/>
      <input port="joint_state" topic="fovea/head/joint_state"/>
      <output port="command" topic="fovea/head/joint_command"/>
    </component>
  </process>
</graph>
