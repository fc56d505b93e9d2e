<graph name="restart">
  <process name="a" restart="sometimes"> <!-- expect: process 'a': restart = 'sometimes' is not one of: never, on-failure, always -->
    <component name="probe_a" plugin="test_periodic_probe" restart_after_errors="-1"/> <!-- expect: component 'probe_a': restart_after_errors = '-1' is not an integer in [0, 1000000] -->
  </process>
  <process name="b" restart="always" max_restarts="ten"> <!-- expect: process 'b': max_restarts = 'ten' is not an integer in [0, 1000000] -->
    <component name="probe_b" plugin="test_periodic_probe"/>
    <component name="probe_n" plugin="test_periodic_probe" nice="20"/> <!-- expect: component 'probe_n': nice = '20' is not an integer in [-20, 19] -->
  </process>
  <process name="c" restart="on-failure" restart_backoff_ms="0.5s"> <!-- expect: process 'c': restart_backoff_ms = '0.5s' is not an integer in [1, 600000] -->
    <component name="probe_c" plugin="test_periodic_probe"/>
  </process>
  <process name="c" restart="always"/> <!-- expect: process 'c' is declared twice -->
</graph>
