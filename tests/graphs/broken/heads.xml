<graph name="heads" namespace="lab//head2"> <!-- expect: <graph> namespace 'lab//head2' has an empty segment (a leading, trailing or double '/'); valid: segments of letters, digits and '_' -->
  <dds discovery_server="127.0.0.1:11811;10.0.0.300:11812"/> <!-- expect: <dds> discovery_server '10.0.0.300:11812': '10.0.0.300' is not an IPv4 address (four numbers 0-255 joined by '.'); expected IP:PORT[;IP:PORT...], e.g. 127.0.0.1:11811 -->
  <process name="p">
    <component name="probe" plugin="test_periodic_probe"/>
  </process>
</graph>
