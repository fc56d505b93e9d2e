<!-- Issue 10's acquisition of a target the image's edge cuts: the head starts looking 15 deg above
     and to the right of a large near target (0.35 m at 0.65 m, 30 deg across), so that only its
     upper part is in view; the search's region is that part, and its centre is not the target's.
     The target then pursues a slow sinusoid. -->
<scenario name="cut_at_start" duration_s="6" seed="21">
  <background texture="building.jpg" distance_m="5" width_m="20" height_m="11"/>
  <head pan_deg="6" tilt_deg="22" version_deg="0" vergence_deg="4"/>
  <target texture="fruits.jpg" width_m="0.35" height_m="0.35"
          azimuth_deg="2" elevation_deg="9" depth_m="0.65">
    <sinusoid field="azimuth_deg" start_s="1.5" end_s="6" amplitude="4" period_s="3"/>
  </target>
</scenario>
