<graph name="plugins_ports">
  <process name="p">
    <component name="camera" plugin="test_pattern_camra"> <!-- expect: component 'camera': unknown plug-in 'test_pattern_camra'; valid plug-ins: disparity, logpolar, test_clock_source, test_disparity_sink, test_faulty, test_image_sink, test_pattern_camera, test_periodic_probe, test_shifted_image, test_status_monitor -->
      <output port="stereo" topic="fovea/t/stereo"/>
    </component>
    <component name="cam2" plugin="test_pattern_camera">
      <output port="images" topic="fovea/t/stereo2"/> <!-- expect: plug-in 'test_pattern_camera' has no output port 'images'; valid output ports: stereo -->
      <input port="stereo" topic="fovea/t/stereo2"/> <!-- expect: plug-in 'test_pattern_camera' has no input port 'stereo'; valid input ports: (none) -->
    </component>
  </process>
</graph>
