<!-- Fixation and tracking on the simulated head (report sections 3 to 5): vergence from disparity
     channels, and pan/tilt from the centroid of the zero-disparity filter with optical-flow and
     Kalman prediction and saccades. The head (camera, motors) and the vision and control side are
     two processes:
       fovea run config/sim_tracking.xml                        # both in one OS process
       fovea run config/sim_tracking.xml --process head &       # or apart, here or on two hosts
       fovea run config/sim_tracking.xml --process vision
     --arg clock=lockstep renders frame k+1 once both controllers answered frame k. -->
<graph name="sim_tracking">
  <arg name="hal" default="sim" doc="sim or real"/>
  <arg name="clock" default="realtime" doc="realtime or lockstep"/>
  <arg name="scenario" default="$(dir)/../hal/sim/scenarios/sinusoid.xml"/>
  <arg name="mode" default="predictive" doc="tracker: predictive (Kalman, flow feed-forward) or reactive"/>
  <arg name="seed" default="1"/>
  <arg name="calibration" default="" doc="real head: fovea calibrate YAML"/>
  <clock source="topic" topic="fovea/clock" if="$(arg clock)==lockstep"/>
  <process name="head">
    <component name="head" plugin="sim_head" if="$(arg hal)==sim">
      <param name="scenario" value="$(arg scenario)"/>
      <param name="clock" value="$(arg clock)"/>
      <param name="answers" value="2"/>
      <param name="seed" value="$(arg seed)"/>
      <param name="noise_sigma" value="1"/>
      <param name="start_fixated" value="true"/>
      <input port="command" topic="fovea/head/joint_command"/>
      <output port="stereo" topic="fovea/head/stereo"/>
      <output port="joint_state" topic="fovea/head/joint_state"/>
      <output port="ground_truth" topic="fovea/sim/ground_truth"/>
      <output port="clock" topic="fovea/clock"/>
    </component>
    <component name="head" plugin="real_head" if="$(arg hal)==real">
      <param name="left" value="v4l2:0"/>
      <param name="right" value="v4l2:1"/>
      <param name="calibration" value="$(arg calibration)"/>
      <input port="command" topic="fovea/head/joint_command"/>
      <output port="stereo" topic="fovea/head/stereo"/>
      <output port="joint_state" topic="fovea/head/joint_state"/>
    </component>
  </process>
  <process name="vision">
    <component name="retina" plugin="logpolar">
      <input port="stereo" topic="fovea/head/stereo"/>
      <output port="logpolar" topic="fovea/vision/logpolar"/>
    </component>
    <component name="disparity" plugin="disparity">
      <param name="min_disparity_px" value="-200"/>
      <param name="max_disparity_px" value="200"/>
      <param name="refine_radius_px" value="4"/>
      <param name="eccentricity_sigma_px" value="20"/>
      <input port="logpolar" topic="fovea/vision/logpolar"/>
      <output port="disparity" topic="fovea/vision/disparity"/>
    </component>
    <component name="vergence" plugin="vergence">
      <param name="kp_per_s" value="11"/>
      <!-- A false match (confidence about 0.1, t = 5.2 s of sinusoid.xml) once turned the eyes
           3.4 deg off; the ZDF then lost the target and pan overshot by 3.6 deg. -->
      <param name="min_confidence" value="0.2"/>
      <input port="disparity" topic="fovea/vision/disparity"/>
      <input port="joint_state" topic="fovea/head/joint_state"/>
      <output port="command" topic="fovea/head/joint_command"/>
    </component>
    <!-- Lower Q and a larger s0 mark more of the target; the orientation test drops the
         near-horizontal background edges that match at any disparity (zdf README). -->
    <component name="zdf" plugin="zdf">
      <param name="quality_threshold" value="2"/>
      <param name="similarity_s0" value="4"/>
      <param name="min_orientation_ratio" value="1"/>
      <input port="logpolar" topic="fovea/vision/logpolar"/>
      <output port="mask" topic="fovea/vision/zdf_mask"/>
    </component>
    <component name="flow" plugin="optical_flow">
      <input port="logpolar" topic="fovea/vision/logpolar"/>
      <input port="mask" topic="fovea/vision/zdf_mask"/>
      <output port="velocity" topic="fovea/vision/target_velocity"/>
    </component>
    <!-- The extent of the largest cluster of marks, not their centroid: the marks are dense
         where the texture has vertical edges and under the fovea (centroid README). -->
    <component name="centroid" plugin="centroid">
      <param name="estimate" value="extent"/>
      <param name="cluster_dilation_cells" value="3"/>
      <param name="extent_trim_cells" value="6"/>
      <input port="mask" topic="fovea/vision/zdf_mask"/>
      <output port="target" topic="fovea/vision/target_raw"/>
    </component>
    <!-- Reactive: the report's scheme, the centroid low-passed (lowpass default, 0.05 s) to a
         proportional pull, no flow feed-forward and no Kalman: issue 5's "purely reactive"
         tracker that prediction must halve. Predictive: the Kalman filter is the filter, so the
         tracker reads the centroid unfiltered (a low-pass in front of it only adds lag, and its
         hop latency: bench/vision); fovea/vision/target is still published, for displays. -->
    <component name="lowpass" plugin="lowpass">
      <input port="target" topic="fovea/vision/target_raw"/>
      <output port="filtered" topic="fovea/vision/target"/>
    </component>
    <!-- One pursuit gain for both modes. centroid_noise_deg is the extent centroid's measured
         scatter about the target (~3-4 px, tracker README). -->
    <component name="tracker" plugin="tracker">
      <param name="mode" value="$(arg mode)"/>
      <param name="position_gain_per_s" value="30"/>
      <param name="centroid_noise_deg" value="0.4"/>
      <param name="flow_feedforward" value="false"/>
      <input port="target" topic="fovea/vision/target" if="$(arg mode)==reactive"/>
      <input port="target" topic="fovea/vision/target_raw" if="$(arg mode)==predictive"/>
      <input port="velocity" topic="fovea/vision/target_velocity"/>
      <input port="joint_state" topic="fovea/head/joint_state"/>
      <output port="command" topic="fovea/head/joint_command"/>
    </component>
    <component name="evaluator" plugin="evaluator" if="$(arg hal)==sim">
      <param name="blend_every_s" value="1"/>
      <input port="ground_truth" topic="fovea/sim/ground_truth"/>
      <input port="joint_state" topic="fovea/head/joint_state"/>
      <input port="stereo" topic="fovea/head/stereo"/>
    </component>
  </process>
</graph>
