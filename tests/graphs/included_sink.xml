<!-- Included by with_include.xml: adds a sink to the 'sink' process. -->
<graph name="included_sink">
  <arg name="topic"/>
  <arg name="prefix" default="inc"/>
  <process name="sink">
    <component name="sink_$(arg prefix)" plugin="test_image_sink">
      <param name="prefix" value="$(arg prefix)"/>
      <input port="stereo" topic="$(arg topic)"/>
    </component>
  </process>
</graph>
