<!-- Two processes of test plug-ins: a test camera publishing 640x480 stereo frames at 30 Hz and
     a sink that checks every frame and measures latency. -->
<graph name="demo_pipeline">
  <arg name="fps" default="30" doc="camera frame rate, Hz"/>
  <process name="head">
    <component name="camera" plugin="test_pattern_camera">
      <param name="fps" value="$(arg fps)"/>
      <output port="stereo" topic="fovea/head/stereo"/>
    </component>
  </process>
  <process name="vision">
    <component name="sink" plugin="test_image_sink">
      <input port="stereo" topic="fovea/head/stereo"/>
    </component>
  </process>
</graph>
