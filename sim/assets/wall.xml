<!-- Wall: two rooms joined by a door, for a 2-d agent. Units: the camera sees [-3.25, 3.25]^2, so one
     unit is 10 px of the reference's 65 px frame. The door is a gap between two mocap wall segments that
     the env places per episode (in the middle in the default layout). The actuators' ctrlrange is set by
     the env to its layout's speed (8 units/s by default, 4 for "random-door"). -->
<mujoco model="wall">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.01" integrator="Euler" gravity="0 0 0">
    <flag warmstart="disable"/>
  </option>
  <visual>
    <headlight ambient="0 0 0" diffuse="0 0 0" specular="0 0 0"/>
    <quality offsamples="0"/>
    <global offwidth="224" offheight="224"/>
  </visual>
  <default>
    <geom contype="0" conaffinity="0" material="flat"/>
    <default class="wall">
      <geom type="box" conaffinity="1" rgba="0.25 0.25 0.3 1"/>
    </default>
  </default>
  <asset>
    <material name="flat" emission="1" specular="0" shininess="0" reflectance="0"/>
  </asset>
  <worldbody>
    <camera name="top" pos="0 0 12.53" xyaxes="1 0 0 0 1 0" fovy="30"/>
    <geom name="floor" type="plane" size="3.5 3.5 0.1" rgba="0.95 0.95 0.95 1"/>
    <geom name="border_left" class="wall" pos="-3.25 0 0.2" size="0.25 3.5 0.2"/>
    <geom name="border_right" class="wall" pos="3.25 0 0.2" size="0.25 3.5 0.2"/>
    <geom name="border_bottom" class="wall" pos="0 -3.25 0.2" size="3.5 0.25 0.2"/>
    <geom name="border_top" class="wall" pos="0 3.25 0.2" size="3.5 0.25 0.2"/>
    <!-- Divider above and below the door; positions set per episode (door width 1.2, half-length 3). -->
    <body name="divider_upper" mocap="true" pos="0 3.6 0.2">
      <geom name="divider_upper" class="wall" size="0.15 3 0.2"/>
    </body>
    <body name="divider_lower" mocap="true" pos="0 -3.6 0.2">
      <geom name="divider_lower" class="wall" size="0.15 3 0.2"/>
    </body>
    <body name="agent" pos="0 0 0.2">
      <joint name="agent_x" type="slide" axis="1 0 0"/>
      <joint name="agent_y" type="slide" axis="0 1 0"/>
      <geom name="agent" type="sphere" size="0.2" mass="1" contype="1" rgba="0.1 0.45 0.85 1"/>
    </body>
  </worldbody>
  <actuator>
    <velocity name="vel_x" joint="agent_x" kv="40" ctrlrange="-4 4"/>
    <velocity name="vel_y" joint="agent_y" kv="40" ctrlrange="-4 4"/>
  </actuator>
</mujoco>
