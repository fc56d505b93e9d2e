<!-- Fixation and tracking on the simulated head (report sections 3 to 5): vergence from disparity
     channels; pan and tilt follow the patch fixated at the start (patch_tracker), or, with
     --arg target=centroid, the report's scheme: the centroid of the zero-disparity filter's mask,
     guided by the patch tracker, which acquires the target and finds it again (centroid README:
     guide). Either way a Kalman filter predicts (--arg mode=reactive: none) and far targets get
     saccades. The zero-disparity filter, flow and centroid run only for target=centroid: nothing
     else reads them (the flow is only watched), and on 2 cores they would slow the rest.
     The head (camera, motors) and the vision and control side are two processes:
       fovea run config/sim_tracking.xml                        # both in one OS process
       fovea run config/sim_tracking.xml --process head &       # or apart, here or on two hosts
       fovea run config/sim_tracking.xml --process vision
       fovea launch config/sim_tracking.xml                     # both as children, supervised
     Under fovea launch a process that crashes or is killed starts again (restart="on-failure"):
     while vision is down the head's watchdog holds it still; a head that starts looking
     elsewhere (start_fixated=false) is what a restarted vision process finds the target from
     (docs/supervision.md).
     --arg clock=lockstep renders frame k+1 once both controllers answered frame k. -->
<graph name="sim_tracking">
  <arg name="hal" default="sim" choices="sim real bench"
       doc="sim or real head; bench: none (bench/graphs/vision.xml plays pre-rendered pairs)"/>
  <arg name="clock" default="realtime" choices="realtime lockstep"/>
  <arg name="scenario" default="$(dir)/../hal/sim/scenarios/sinusoid.xml"/>
  <arg name="mode" default="predictive" choices="predictive reactive"
       doc="tracker: predictive (Kalman) or reactive"/>
  <arg name="target" default="patch" choices="patch centroid"
       doc="what pan and tilt follow: the patch tracker's target, or the ZDF mask's centroid (the report's scheme) guided by it"/>
  <arg name="target_topic" default="fovea/vision/target_$(arg target)" doc="(derived from target)"/>
  <arg name="seed" default="1"/>
  <arg name="camera_latency_ms" default="40" doc="simulated camera: exposure to delivery (hal/README.md)"/>
  <arg name="camera_jitter_ms" default="5" doc="simulated camera: std-dev of that delay"/>
  <arg name="camera_drop_rate" default="0.01" doc="simulated camera: fraction of frames lost"/>
  <arg name="width" default="640" doc="simulated camera: image width (px; bench/heads runs many heads at 160)"/>
  <arg name="height" default="480" doc="simulated camera: image height (px)"/>
  <arg name="focal_px" default="534" doc="simulated camera: focal length (px; 534 x width / 640 keeps the field of view)"/>
  <arg name="start_fixated" default="true" doc="simulated head: start fixating the target (else at the scenario's head pose)"/>
  <arg name="calibration" default="" doc="real head: fovea calibrate YAML"/>
  <arg name="security" default="" doc="DDS Security: a folder made by scripts/make-certs; each process authenticates as DIR/PROCESS (DIR/graph in one OS process); empty: off"/>
  <!-- In an included file (bench/graphs/vision.xml) security is empty and this is skipped: the
       including graph declares its own. -->
  <dds security="$(arg security)" if="$(arg security)!="/>
  <clock source="topic" topic="fovea/clock" if="$(arg clock)==lockstep"/>
  <process name="head" restart="on-failure" restart_backoff_ms="500" max_restarts="10">
    <component name="head" plugin="sim_head" if="$(arg hal)==sim">
      <param name="scenario" value="$(arg scenario)"/>
      <param name="clock" value="$(arg clock)"/>
      <param name="answers" value="2"/>
      <param name="seed" value="$(arg seed)"/>
      <param name="noise_sigma" value="1"/>
      <param name="start_fixated" value="$(arg start_fixated)"/>
      <param name="width" value="$(arg width)"/>
      <param name="height" value="$(arg height)"/>
      <param name="focal_px" value="$(arg focal_px)"/>
      <param name="camera_latency_ms" value="$(arg camera_latency_ms)"/>
      <param name="camera_jitter_ms" value="$(arg camera_jitter_ms)"/>
      <param name="camera_drop_rate" value="$(arg camera_drop_rate)"/>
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
  <process name="vision" restart="on-failure" restart_backoff_ms="500" max_restarts="10">
    <!-- The report's retina and disparity. With the centroid they are the control path; with the
         patch they feed only what people watch (vergence reads the patch's own disparity), and
         at nice 19 they slow the control path less on 2 cores: bench/vision, patch, idle
         machine, StereoImage to the later command, median 1.50 ms at nice 0, 1.24 at 10, 1.11
         at 19 (pan/tilt 0.93), 0.72-0.84 without them. -->
    <component name="retina" plugin="logpolar" if="$(arg target)==centroid">
      <param name="width_px" value="$(arg width)"/>
      <param name="height_px" value="$(arg height)"/>
      <input port="stereo" topic="fovea/head/stereo"/>
      <output port="logpolar" topic="fovea/vision/logpolar"/>
    </component>
    <component name="retina" plugin="logpolar" nice="19" if="$(arg target)==patch">
      <param name="width_px" value="$(arg width)"/>
      <param name="height_px" value="$(arg height)"/>
      <input port="stereo" topic="fovea/head/stereo"/>
      <output port="logpolar" topic="fovea/vision/logpolar"/>
    </component>
    <component name="disparity" plugin="disparity" if="$(arg target)==centroid">
      <param name="min_disparity_px" value="-200"/>
      <param name="max_disparity_px" value="200"/>
      <param name="refine_radius_px" value="4"/>
      <param name="eccentricity_sigma_px" value="20"/>
      <input port="logpolar" topic="fovea/vision/logpolar"/>
      <output port="disparity" topic="fovea/vision/disparity"/>
    </component>
    <component name="disparity" plugin="disparity" nice="19" if="$(arg target)==patch">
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
      <!-- The report's disparity of the fovea (log-polar channels) with the centroid; with the
           patch, the patch's own disparity in the two eyes: the tracked object's, to a tenth of
           a pixel, where the fovea's mixes in whatever else it covers (an occluder crossing, the
           background beside a small target). -->
      <input port="disparity" topic="fovea/vision/disparity" if="$(arg target)==centroid"/>
      <input port="disparity" topic="fovea/vision/patch_disparity" if="$(arg target)==patch"/>
      <input port="joint_state" topic="fovea/head/joint_state"/>
      <param name="hold_while_target_lost" value="true"/>
      <input port="target" topic="$(arg target_topic)"/>
      <output port="command" topic="fovea/head/joint_command"/>

    </component>
    <!-- Lower Q and a larger s0 mark more of the target; the orientation test drops the
         near-horizontal background edges that match at any disparity (zdf README). -->
    <component name="zdf" if="$(arg target)==centroid" plugin="zdf">
      <param name="quality_threshold" value="2"/>
      <param name="similarity_s0" value="4"/>
      <param name="min_orientation_ratio" value="1"/>
      <input port="logpolar" topic="fovea/vision/logpolar"/>
      <output port="mask" topic="fovea/vision/zdf_mask"/>
    </component>
    <!-- The flow is for watching: the tracker does not read it (centroid README: guide; on 8 of
         seed 10's scenarios it drove the head to a joint limit, with or without a gate after
         saccades), so it runs at nice 19. -->
    <component name="flow" if="$(arg target)==centroid" plugin="optical_flow" nice="19">
      <input port="logpolar" topic="fovea/vision/logpolar"/>
      <input port="mask" topic="fovea/vision/zdf_mask"/>
      <output port="velocity" topic="fovea/vision/target_velocity"/>
    </component>
    <!-- The extent of the largest cluster of marks, not their centroid: the marks are dense
         where the texture has vertical edges and under the fovea (centroid README). -->
    <component name="centroid" if="$(arg target)==centroid" plugin="centroid">
      <param name="estimate" value="extent"/>
      <param name="cluster_dilation_cells" value="3"/>
      <param name="extent_trim_cells" value="6"/>
      <input port="mask" topic="fovea/vision/zdf_mask"/>
      <!-- The patch tracker guides it (centroid README: guide): it acquires the target from a
           start that is not fixated, follows jumps and finds the target again, where the mask
           marks whatever lies at the eyes' depth; the mask's centroid is what pan and tilt follow
           while it agrees with the patch's. -->
      <input port="guide" topic="fovea/vision/target_patch"/>
      <output port="target" topic="fovea/vision/target_centroid"/>
    </component>
    <!-- What pan and tilt follow ($(arg target)): the patch the eyes fixate at the start, found
         again in each pair by normalised correlation (patch_tracker README: sub-pixel, and not
         moved by where the target's texture has its edges, as the ZDF centroid is: 0.4 deg high
         on this target), or the centroid (the report's scheme). Reactive: that estimate
         low-passed (lowpass default, 0.05 s) to a proportional pull, no flow feed-forward and no
         Kalman: issue 5's "purely reactive" tracker that prediction must halve. Predictive: the
         Kalman filter is the filter, so the tracker reads the estimate unfiltered (a low-pass in
         front of it only adds lag, and its hop latency: bench/vision). -->
    <component name="patch" plugin="patch_tracker">
      <input port="stereo" topic="fovea/head/stereo"/>
      <!-- A head that starts fixating its target takes the template at the image centre (what it
           fixates); otherwise, and after every loss either way, at the nearest large textured
           object a search of the pair finds (components/finder: the acquisition policy). -->
      <param name="acquire" value="centre" if="$(arg start_fixated)==true"/>
      <param name="acquire" value="finder" if="$(arg start_fixated)==false"/>
      <input port="joint_state" topic="fovea/head/joint_state"/>
      <output port="target" topic="fovea/vision/target_patch"/>
      <output port="candidate" topic="fovea/vision/candidate"/>
      <output port="disparity" topic="fovea/vision/patch_disparity"/>

    </component>
    <component name="lowpass" plugin="lowpass">
      <input port="target" topic="$(arg target_topic)"/>
      <output port="filtered" topic="fovea/vision/target"/>
    </component>
    <!-- One pursuit gain for both modes: 20/s with the patch (30/s oscillated in realtime, where
         rendering and processing put about a frame between image and command; lockstep RMS 0.152
         deg at 20/s, 0.156 at 30/s), 30/s with the centroid. centroid_noise_deg is the
         measurement's scatter about the target: the patch's ~0.05 deg; the extent centroid's ~10
         px from image to image about the small targets of the generated suites (centroid README:
         guide), where 0.4 deg (~3-4 px, the baboon of sinusoid.xml) let that scatter through to
         the head (8 of seed 10's scenarios: gaze RMS 0.8-2.4 deg at 0.4, 0.5-1.5 at 2.0). -->
    <component name="tracker" plugin="tracker">
      <param name="mode" value="$(arg mode)"/>
      <param name="position_gain_per_s" value="20" if="$(arg target)==patch"/>
      <param name="position_gain_per_s" value="30" if="$(arg target)==centroid"/>
      <param name="centroid_noise_deg" value="0.05" if="$(arg target)==patch"/>
      <param name="centroid_noise_deg" value="2.0" if="$(arg target)==centroid"/>
      <param name="flow_feedforward" value="false"/>
      <!-- The simulated head's cameras sit 0.07 m in front of its pan and tilt axes (eye axes
           0.05 m, optical centres 0.02 m more: hal/sim/head_kinematics.hpp); a real head's are
           where its mechanics put them (tracker README: parallax). -->
      <param name="camera_offset_m" value="0.07"/>
      <input port="target" topic="fovea/vision/target" if="$(arg mode)==reactive"/>
      <input port="target" topic="$(arg target_topic)" if="$(arg mode)==predictive"/>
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
