<graph name="params">
  <process name="p">
    <component name="camera" plugin="test_pattern_camera">
      <param name="fps" value="fast"/> <!-- expect: component 'camera': parameter 'fps' = 'fast' is not a finite number -->
      <param name="width" value="1280"/> <!-- expect: parameter 'width' = 1280 is out of range [1, 640] -->
      <param name="heigth" value="480"/> <!-- expect: unknown parameter 'heigth' for plug-in 'test_pattern_camera'; valid parameters: fps, width, height, frames -->
      <output port="stereo" topic="fovea/t/stereo"/>
    </component>
    <component name="sink" plugin="test_image_sink">
      <param name="check" value="maybe"/> <!-- expect: parameter 'check' = 'maybe' is not a bool -->
      <input port="stereo" topic="fovea/t/stereo"/>
    </component>
  </process>
</graph>
