<!-- PushT: a disc pusher and a T-shaped block on a table, seen from above. Units: 1 = 100 px of the
     reference's 512 px canvas; the table is [-2.56, 2.56]^2. The block slides with viscous and dry
     friction on its planar joints (the table plane itself is visual only); the pusher is driven by a PD
     controller that the env computes every physics step. -->
<mujoco model="push_t">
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
    <default class="border">
      <geom type="box" conaffinity="1" rgba="0.3 0.3 0.3 1"/>
    </default>
    <default class="dynamic">
      <geom contype="1" conaffinity="1" condim="3" friction="0.5 0.005 0.0001"/>
    </default>
  </default>
  <asset>
    <material name="flat" emission="1" specular="0" shininess="0" reflectance="0"/>
  </asset>
  <worldbody>
    <camera name="top" pos="0 0 9.86" xyaxes="1 0 0 0 1 0" fovy="30"/>
    <geom name="table" type="plane" size="2.7 2.7 0.1" rgba="0.96 0.96 0.96 1"/>
    <geom name="border_left" class="border" pos="-2.61 0 0.15" size="0.05 2.66 0.15"/>
    <geom name="border_right" class="border" pos="2.61 0 0.15" size="0.05 2.66 0.15"/>
    <geom name="border_bottom" class="border" pos="0 -2.61 0.15" size="2.66 0.05 0.15"/>
    <geom name="border_top" class="border" pos="0 2.61 0.15" size="2.66 0.05 0.15"/>
    <!-- The T: a 1.2 x 0.3 bar and a 0.3 x 0.9 stem; the body origin is the T's centre of area. -->
    <body name="block" pos="0 0 0.15">
      <joint name="block_x" type="slide" axis="1 0 0" damping="5" frictionloss="0.3"/>
      <joint name="block_y" type="slide" axis="0 1 0" damping="5" frictionloss="0.3"/>
      <joint name="block_rot" type="hinge" axis="0 0 1" damping="0.5" frictionloss="0.03"/>
      <geom name="block_bar" class="dynamic" type="box" pos="0 -0.257 0" size="0.6 0.15 0.15" mass="0.57"
            rgba="0.47 0.53 0.6 1"/>
      <geom name="block_stem" class="dynamic" type="box" pos="0 0.343 0" size="0.15 0.45 0.15" mass="0.43"
            rgba="0.47 0.53 0.6 1"/>
    </body>
    <body name="agent" pos="0 0 0.15">
      <joint name="agent_x" type="slide" axis="1 0 0"/>
      <joint name="agent_y" type="slide" axis="0 1 0"/>
      <geom name="agent" class="dynamic" type="sphere" size="0.15" mass="5" rgba="0.25 0.41 0.88 1"/>
    </body>
  </worldbody>
  <actuator>
    <motor name="force_x" joint="agent_x"/>
    <motor name="force_y" joint="agent_y"/>
  </actuator>
</mujoco>
