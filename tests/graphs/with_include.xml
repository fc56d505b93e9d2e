<graph name="with_include">
  <arg name="use_second" default="true"/>
  <process name="cam">
    <component name="camera" plugin="test_pattern_camera">
      <param name="fps" value="50"/>
      <output port="stereo" topic="fovea/test/stereo"/>
    </component>
  </process>
  <include file="included_sink.xml">
    <arg name="topic" value="fovea/test/stereo"/>
  </include>
  <include file="included_sink.xml" if="$(arg use_second)">
    <arg name="topic" value="fovea/test/stereo"/>
    <arg name="prefix" value="second"/>
  </include>
</graph>
