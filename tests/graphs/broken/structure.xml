<graph name="structure">
  <arg name="rate" default="10"/>
  <arg name="mode" default="fast" choices="slow steady"/> <!-- expect: arg 'mode' = 'fast' is not one of: slow, steady -->
  <proces name="typo"/> <!-- expect: unknown element <proces> in <graph>; valid elements: arg, clock, dds, include, process -->
  <process name="p" colour="red"> <!-- expect: unknown attribute 'colour' on <process>; valid attributes: name, restart, restart_backoff_ms, max_restarts, if, unless -->
    <component name="probe" plugin="test_periodic_probe">
      <param name="rate_hz" value="$(arg rat)"/> <!-- expect: unknown arg 'rat'; declared args: mode, rate -->
    </component>
    <component name="probe" plugin="test_periodic_probe"/> <!-- expect: component name 'probe' is already used at -->
    <component plugin="test_periodic_probe"/> <!-- expect: <component> needs a 'name' attribute -->
  </process>
  <include file="does_not_exist.xml"/> <!-- expect: graph file -->
  <clock source="gps"/> <!-- expect: <clock> source 'gps' is not one of: system, topic -->
</graph>
