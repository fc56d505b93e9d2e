<!-- A target 1 m away on a slow circle (+-6 degrees, 8 s a turn) that never ends (duration_s 0):
     for runs that last as long as their test or soak does (launch_test's kill -9 of each process,
     bench/soak). Slow enough that a restarted vision process finds the target again wherever the
     stopped head left it, fast enough that staying in the fovea for a second takes pursuit. -->
<scenario name="endless_circle" duration_s="0" seed="5">
  <background texture="building.jpg" distance_m="5" width_m="12" height_m="9"/>
  <target texture="baboon.jpg" width_m="0.3" height_m="0.3"
          azimuth_deg="0" elevation_deg="8.6269" depth_m="1.0">
    <sinusoid field="azimuth_deg" start_s="0" end_s="1000000" amplitude="6" period_s="8"/>
    <sinusoid field="elevation_deg" start_s="0" end_s="1000000" amplitude="6" period_s="8" phase_deg="90"/>
  </target>
</scenario>
