<!-- Smooth pursuit: a sinusoid in azimuth, a ramp in depth, then a random walk. -->
<scenario name="pursuit" duration_s="20" seed="7">
  <background texture="building.jpg" distance_m="5" width_m="12" height_m="9"/>
  <target texture="HappyFish.jpg" width_m="0.25" height_m="0.25" depth_m="1.0">
    <sinusoid field="azimuth_deg" start_s="0" end_s="8" amplitude="15" period_s="4"/>
    <ramp start_s="8" end_s="12" depth_m="0.5"/>
    <random_walk field="elevation_deg" start_s="12" end_s="20" step_std="0.3" interval_s="0.05"/>
  </target>
</scenario>
