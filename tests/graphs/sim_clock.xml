<!-- Graph time from a simulator: a periodic probe paced by ClockTick samples. -->
<graph name="sim_clock">
  <clock source="topic" topic="fovea/test/clock"/>
  <process name="all">
    <component name="clock" plugin="test_clock_source">
      <param name="rate_hz" value="200"/>
      <param name="step_ms" value="50"/>
      <output port="clock" topic="fovea/test/clock"/>
    </component>
    <component name="probe" plugin="test_periodic_probe">
      <param name="rate_hz" value="2"/>
    </component>
  </process>
</graph>
