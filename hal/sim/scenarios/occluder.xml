<!-- Objects besides the target: a bar crosses in front of the target between 2 s and 4 s (it hides
     the target from each eye in turn: HeadGroundTruth.target_occluded), a box moves behind it,
     and the target jumps 8 deg right at 5 s (target_jumps counts it). The head starts verged at
     1 m, looking 2 deg left of the target (without start_fixated). -->
<scenario name="occluder" duration_s="7" seed="4">
  <background texture="building.jpg" distance_m="5" width_m="12" height_m="9"/>
  <head pan_deg="-2" tilt_deg="-7" vergence_deg="11"/>
  <target texture="baboon.jpg" width_m="0.3" height_m="0.3"
          azimuth_deg="0" elevation_deg="0" depth_m="1.0">
    <step at_s="5" azimuth_deg="8"/>
  </target>
  <object name="bar" texture="checkerboard:2x8" width_m="0.08" height_m="0.6"
          azimuth_deg="-25" elevation_deg="5" depth_m="0.6">
    <ramp start_s="2" end_s="4" azimuth_deg="25"/>
  </object>
  <object name="box" texture="fruits.jpg" width_m="0.6" height_m="0.45"
          azimuth_deg="-8" elevation_deg="0" depth_m="2.5">
    <random_walk field="azimuth_deg" start_s="0" end_s="7" step_std="0.4" interval_s="0.1"/>
  </object>
</scenario>
