<graph name="syntax">
  <process name="p">
    <component name="camera" plugin="test_pattern_camera">
      <param name="fps" value="30"> <!-- expect: XML syntax error: an element is not closed (or closed by the wrong tag): <param> -->
    </component>
  </process>
</graph>
