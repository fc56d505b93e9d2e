<graph name="fails">
  <process name="p">
    <component name="camera" plugin="test_pattern_camera">
      <output port="stereo" topic="fovea/t/stereo"/>
    </component>
    <component name="faulty" plugin="test_faulty">
      <param name="fail_configure" value="true"/>
      <input port="stereo" topic="fovea/t/stereo"/>
    </component>
  </process>
</graph>
