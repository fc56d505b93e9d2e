<!-- A two-component pipeline: a test camera and a sink, in two processes of one graph. -->
<graph name="pipeline">
  <arg name="fps" default="30" doc="camera frame rate"/>
  <arg name="frames" default="0" doc="frames to publish (0: no limit)"/>
  <process name="cam">
    <component name="camera" plugin="test_pattern_camera">
      <param name="fps" value="$(arg fps)"/>
      <param name="frames" value="$(arg frames)"/>
      <output port="stereo" topic="fovea/test/stereo"/>
    </component>
  </process>
  <process name="sink">
    <component name="sink" plugin="test_image_sink">
      <input port="stereo" topic="fovea/test/stereo"/>
    </component>
  </process>
</graph>
