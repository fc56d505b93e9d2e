<!-- Issue 10's saccade test: a target 1 m away that jumps in direction (9 deg, then 12 and 15 deg
     the other way, then up), pursued by a slow sinusoid in between. -->
<scenario name="jumps" duration_s="10" seed="5">
  <background texture="building.jpg" distance_m="5" width_m="12" height_m="9"/>
  <target texture="baboon.jpg" width_m="0.3" height_m="0.3"
          azimuth_deg="0" elevation_deg="8.6269" depth_m="1.0">
    <step at_s="2" azimuth_deg="9"/>
    <step at_s="4" azimuth_deg="-3" elevation_deg="2"/>
    <step at_s="6" azimuth_deg="12" elevation_deg="10"/>
    <sinusoid field="azimuth_deg" start_s="6.5" end_s="8" amplitude="3" period_s="1.5"/>
    <step at_s="8.5" azimuth_deg="-3" elevation_deg="-2"/>
  </target>
</scenario>
