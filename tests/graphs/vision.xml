<!-- The vision pipeline on a photograph with a known disparity: camera -> logpolar -> disparity. -->
<graph name="vision">
  <arg name="image" default="/usr/share/doc/opencv-doc/examples/data/fruits.jpg" doc="photograph"/>
  <arg name="shift_px" default="0" doc="true disparity, px"/>
  <arg name="encoding" default="bgr8" doc="bgr8 or mono8"/>
  <arg name="method" default="ncc" doc="ncc, ssd1 or ssd3"/>
  <arg name="frames" default="0" doc="frames to publish (0: no limit)"/>
  <arg name="fps" default="20" doc="camera frame rate"/>
  <arg name="parallel_eyes" default="false" doc="logpolar: the right eye on a second thread"/>
  <process name="vision">
    <component name="camera" plugin="test_shifted_image">
      <param name="image" value="$(arg image)"/>
      <param name="shift_px" value="$(arg shift_px)"/>
      <param name="encoding" value="$(arg encoding)"/>
      <param name="fps" value="$(arg fps)"/>
      <param name="frames" value="$(arg frames)"/>
      <param name="stamp_base_ns" value="1000"/>
      <output port="stereo" topic="fovea/test/stereo"/>
    </component>
    <component name="retina" plugin="logpolar">
      <param name="parallel_eyes" value="$(arg parallel_eyes)"/>
      <input port="stereo" topic="fovea/test/stereo"/>
      <output port="logpolar" topic="fovea/test/logpolar"/>
    </component>
    <component name="disparity" plugin="disparity">
      <param name="method" value="$(arg method)"/>
      <input port="logpolar" topic="fovea/test/logpolar"/>
      <output port="disparity" topic="fovea/test/disparity"/>
    </component>
    <component name="sink" plugin="test_disparity_sink">
      <input port="disparity" topic="fovea/test/disparity"/>
    </component>
  </process>
</graph>
