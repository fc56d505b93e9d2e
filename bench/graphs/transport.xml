<!-- Per-hop image latency between two fovea components (bench/transport_bench runs it). -->
<graph name="transport_bench">
  <arg name="rate_hz" default="100"/>
  <arg name="frames" default="400"/>
  <process name="source">
    <component name="source" plugin="bench_image_source">
      <param name="rate_hz" value="$(arg rate_hz)"/>
      <param name="frames" value="$(arg frames)"/>
      <output port="stereo" topic="fovea/bench/stereo"/>
    </component>
  </process>
  <process name="sink">
    <component name="sink" plugin="bench_image_sink">
      <input port="stereo" topic="fovea/bench/stereo"/>
    </component>
  </process>
</graph>
