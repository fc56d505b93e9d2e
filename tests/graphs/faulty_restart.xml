<!-- restart_test: a component whose steps throw, re-created after restart_after_errors errors in a
     row (or never, when its errors are not in a row). -->
<graph name="faulty_restart">
  <arg name="throw_every" default="1"/>
  <arg name="restart_after_errors" default="3"/>
  <process name="p">
    <component name="camera" plugin="test_pattern_camera">
      <param name="fps" value="50"/>
      <param name="width" value="64"/>
      <param name="height" value="48"/>
      <output port="stereo" topic="fovea/t/stereo"/>
    </component>
    <component name="faulty" plugin="test_faulty" restart_after_errors="$(arg restart_after_errors)">
      <param name="throw_every" value="$(arg throw_every)"/>
      <input port="stereo" topic="fovea/t/stereo"/>
    </component>
    <component name="sink" plugin="test_image_sink">
      <input port="stereo" topic="fovea/t/stereo"/>
    </component>
  </process>
</graph>
