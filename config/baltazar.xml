<!-- The tracking graph of sim_tracking.xml on the real head: two V4L2 cameras (undistorted with a
     `fovea calibrate` file) and the libgpiod stepper board. Nothing else changes.
       fovea run config/baltazar.xml --arg calibration=stereo.yml -->
<graph name="baltazar">
  <arg name="calibration" default="" doc="fovea calibrate YAML; empty: no undistortion"/>
  <arg name="target" default="patch" choices="patch centroid" doc="as sim_tracking.xml"/>
  <include file="sim_tracking.xml">
    <arg name="hal" value="real"/>
    <arg name="target" value="$(arg target)"/>
    <arg name="calibration" value="$(arg calibration)"/>
  </include>
</graph>
