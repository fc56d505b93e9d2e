<!-- hal/sim/scenarios/static.xml for as long as the interop test may need: a static target one
     metre ahead, in front of a building; the test ends the run, not the scenario. -->
<scenario name="static_long" duration_s="600" seed="1">
  <background texture="building.jpg" distance_m="5" width_m="12" height_m="9"/>
  <target texture="baboon.jpg" width_m="0.3" height_m="0.3"
          azimuth_deg="0" elevation_deg="0" depth_m="1.0"/>
</scenario>
