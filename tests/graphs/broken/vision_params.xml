<graph name="vision_params">
  <process name="p">
    <component name="camera" plugin="test_shifted_image">
      <param name="image" value="/usr/share/doc/opencv-doc/examples/data/fruits.jpg"/>
      <output port="stereo" topic="fovea/t/stereo"/>
    </component>
    <component name="retina" plugin="logpolar">
      <param name="sectors" value="300"/> <!-- expect: component 'retina': parameter 'sectors' = 300 is out of range [4, 256] -->
      <param name="encoding" value="rgb8"/> <!-- expect: component 'retina': parameter 'encoding' = 'rgb8' is not one of: same, mono8 -->
      <input port="stereo" topic="fovea/t/stereo"/>
      <output port="logpolar" topic="fovea/t/logpolar"/>
    </component>
    <component name="disparity" plugin="disparity">
      <param name="method" value="sad"/> <!-- expect: component 'disparity': parameter 'method' = 'sad' is not one of: ncc, ssd1, ssd3 -->
      <param name="channels" value="1000"/> <!-- expect: component 'disparity': parameter 'channels' = 1000 is out of range [2, 512] -->
      <input port="logpolar" topic="fovea/t/logpolar"/>
      <output port="disparity" topic="fovea/t/disparity"/>
    </component>
  </process>
</graph>
