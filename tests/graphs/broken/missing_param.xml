<graph name="missing_param">
  <process name="p">
    <component name="clock" plugin="test_clock_source"/> <!-- expect: component 'clock': missing parameter 'step_ms' (double, graph time per tick); plug-in 'test_clock_source' has no default for it -->
    <component name="clock2" plugin="test_clock_source">
      <param name="step_ms" value="0"/> <!-- expect: component 'clock2': parameter 'step_ms' = 0 is out of range [0.001, 1000] -->
      <output port="clock" topic="fovea/t/clock"/>
    </component>
  </process>
</graph>
