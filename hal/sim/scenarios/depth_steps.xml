<!-- Steps in depth, then in direction: exercises vergence, then saccades. -->
<scenario name="depth_steps" duration_s="12" seed="1">
  <background texture="building.jpg" distance_m="5" width_m="12" height_m="9"/>
  <target texture="fruits.jpg" width_m="0.3" height_m="0.3" depth_m="1.2">
    <step at_s="2" depth_m="0.6"/>
    <step at_s="4" depth_m="2.0"/>
    <step at_s="6" azimuth_deg="10" elevation_deg="5"/>
    <step at_s="8" azimuth_deg="-10" elevation_deg="-5"/>
    <step at_s="10" azimuth_deg="0" elevation_deg="0" depth_m="1.0"/>
  </target>
</scenario>
