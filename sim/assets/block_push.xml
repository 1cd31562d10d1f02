<!-- Block Pushing: a disc pusher and two blocks to push into their target squares (red block to the
     red square, green to green), seen from above. Units and pusher as in push_t.xml. Body frames sit at
     the origin so that slide-joint positions are world coordinates. -->
<mujoco model="block_push">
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
    <default class="block_joint">
      <joint damping="5" frictionloss="0.3"/>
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
    <!-- Target squares (visual only), slightly above the table. -->
    <geom name="target_1" type="box" pos="-1.2 1.5 0.001" size="0.3 0.3 0.001" rgba="0.98 0.75 0.75 1"/>
    <geom name="target_2" type="box" pos="1.2 1.5 0.001" size="0.3 0.3 0.001" rgba="0.75 0.95 0.75 1"/>
    <body name="block_1" pos="0 0 0.2">
      <joint name="block_1_x" class="block_joint" type="slide" axis="1 0 0"/>
      <joint name="block_1_y" class="block_joint" type="slide" axis="0 1 0"/>
      <joint name="block_1_rot" class="block_joint" type="hinge" axis="0 0 1" damping="0.3" frictionloss="0.02"/>
      <geom name="block_1" class="dynamic" type="box" size="0.2 0.2 0.2" mass="0.6" rgba="0.85 0.2 0.2 1"/>
    </body>
    <body name="block_2" pos="0 0 0.2">
      <joint name="block_2_x" class="block_joint" type="slide" axis="1 0 0"/>
      <joint name="block_2_y" class="block_joint" type="slide" axis="0 1 0"/>
      <joint name="block_2_rot" class="block_joint" type="hinge" axis="0 0 1" damping="0.3" frictionloss="0.02"/>
      <geom name="block_2" class="dynamic" type="box" size="0.2 0.2 0.2" mass="0.6" rgba="0.2 0.65 0.25 1"/>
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
