<graph name="topics">
  <process name="p">
    <component name="camera" plugin="test_pattern_camera">
      <output port="stereo" topic="fovea/t/shared"/>
    </component>
    <component name="clock" plugin="test_clock_source">
      <param name="step_ms" value="10"/>
      <output port="clock" topic="fovea/t/shared"/> <!-- expect: binds topic 'fovea/t/shared' as fovea::msg::ClockTick, but component 'camera' output 'stereo' at -->
    </component>
    <component name="sink" plugin="test_image_sink">
      <input port="stereo" topic="fovea/t/nobody"/> <!-- expect: reads topic 'fovea/t/nobody', which nothing in the graph writes -->
    </component>
    <component name="sink2" plugin="test_image_sink">
      <param name="prefix" value="s2"/>
      <input port="stereo" topic="fovea/t/from_outside" external="true"/>
    </component>
  </process>
</graph>
