<!-- Issue 5's pursuit test: a target 1 m away moving on a sinusoid of +-10 degrees at 0.5 Hz in
     azimuth and in elevation (a quarter period apart: a circle), around the eyes' height. -->
<scenario name="sinusoid" duration_s="10" seed="3">
  <background texture="building.jpg" distance_m="5" width_m="12" height_m="9"/>
  <target texture="baboon.jpg" width_m="0.3" height_m="0.3"
          azimuth_deg="0" elevation_deg="8.6269" depth_m="1.0">
    <sinusoid field="azimuth_deg" start_s="0" end_s="10" amplitude="10" period_s="2"/>
    <sinusoid field="elevation_deg" start_s="0" end_s="10" amplitude="10" period_s="2" phase_deg="90"/>
  </target>
</scenario>
