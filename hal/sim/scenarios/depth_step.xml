<!-- Issue 5's vergence test: a target straight ahead of the eyes steps from 1.0 m to 0.5 m at 1 s.
     The eyes sit 0.15 m above the base origin (default geometry), so the target is kept level with
     them: elevation = asin(0.15 / range). -->
<scenario name="depth_step" duration_s="3" seed="1">
  <background texture="building.jpg" distance_m="5" width_m="12" height_m="9"/>
  <target texture="baboon.jpg" width_m="0.3" height_m="0.3"
          azimuth_deg="0" elevation_deg="8.6269" depth_m="1.0">
    <step at_s="1" depth_m="0.5" elevation_deg="17.4576"/>
  </target>
</scenario>
