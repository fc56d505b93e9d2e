<!-- The vision and control side of config/sim_tracking.xml, unchanged, fed by bench_frame_player
     with pre-rendered pairs instead of the simulated head (bench/vision runs it):
       pacing=rate     end-to-end latency, StereoImage published -> JointCommand answering it
       pacing=answers  throughput: the next pair once vergence and tracker both answered -->
<graph name="vision_bench">
  <arg name="pacing" default="rate" doc="rate or answers"/>
  <arg name="rate_hz" default="30"/>
  <arg name="frames" default="300"/>
  <arg name="warmup" default="30"/>
  <arg name="target" default="patch" choices="patch centroid" doc="as config/sim_tracking.xml"/>
  <arg name="security" default="" doc="DDS Security: a folder made by scripts/make-certs; each process authenticates as DIR/PROCESS (DIR/graph in one OS process); empty: off"/>
  <dds security="$(arg security)" if="$(arg security)!="/>
  <include file="$(dir)/../../config/sim_tracking.xml">
    <arg name="hal" value="bench"/>
    <arg name="target" value="$(arg target)"/>
  </include>
  <process name="head">
    <component name="player" plugin="bench_frame_player">
      <param name="scenario" value="$(dir)/../../hal/sim/scenarios/static.xml"/>
      <param name="pacing" value="$(arg pacing)"/>
      <param name="rate_hz" value="$(arg rate_hz)"/>
      <param name="frames" value="$(arg frames)"/>
      <param name="warmup" value="$(arg warmup)"/>
      <param name="answers" value="2"/>
      <input port="command" topic="fovea/head/joint_command"/>
      <output port="stereo" topic="fovea/head/stereo"/>
      <output port="joint_state" topic="fovea/head/joint_state"/>
    </component>
  </process>
</graph>
