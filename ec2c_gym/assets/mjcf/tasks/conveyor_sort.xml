<!--
  EC2C-ConveyorSort: grasp a box from a moving conveyor and drop it into the bin for its mass.

  Conveyor: the belt surface is a long, thin slab ("belt") on a slide joint along the base y axis,
  driven by a velocity actuator ("belt_drive", ctrl = belt velocity in m/s, stiff kv so that the
  object's weight and the gripper's pull do not slow it). The object rests on the slab and is
  carried by friction only: nothing moves it but the contact with the belt, and once it is
  lifted off the belt nothing carries it. The belt runs from +y (the robot's left) toward -y at
  x = 0.32 m; its top surface is at z = 0.045 m. The slab is 1.6 m long so that the object never
  runs off it within an episode; the static frame under it ("conveyor_frame") is visual only.

  Object: a 40 x 35 x 50 mm box (x, y, z), the same geometry and appearance whatever its mass.
  The env sets its mass (and scales its inertia) per episode from the nominal values here.

  Bins: open boxes beyond the belt, inner 110 x 110 mm, walls 70 mm high. "bin_light" (blue)
  at (0.48, +0.12) takes light objects, "bin_heavy" (red) at (0.48, -0.12) takes heavy ones.
-->
<mujoco model="conveyor_sort">
  <include file="../arx_r5/scene.xml"/>

  <asset>
    <texture name="belt_stripes" type="2d" builtin="checker" rgb1="0.12 0.12 0.13" rgb2="0.2 0.2 0.22" width="64" height="64"/>
    <material name="belt" texture="belt_stripes" texrepeat="1 16" reflectance="0"/>
    <material name="conveyor_frame" rgba="0.55 0.57 0.6 1"/>
    <material name="object" rgba="0.85 0.65 0.15 1"/>
    <material name="bin_light" rgba="0.25 0.45 0.85 1"/>
    <material name="bin_heavy" rgba="0.85 0.3 0.22 1"/>
  </asset>

  <default>
    <default class="belt">
      <geom type="box" contype="1" conaffinity="3" condim="4" friction="1.0 0.02 0.001" solref="0.004 1" material="belt"/>
    </default>
    <default class="object">
      <geom type="box" contype="1" conaffinity="3" condim="4" friction="1.0 0.01 0.001" solref="0.004 1"
            solimp="0.95 0.99 0.0005" density="0" material="object"/>
    </default>
    <default class="bin_wall">
      <geom type="box" contype="1" conaffinity="3" condim="4" friction="0.8 0.02 0.001" solref="0.004 1"/>
    </default>
  </default>

  <worldbody>
    <camera name="conveyor" pos="0.32 -0.55 0.45" xyaxes="1 0 0 0 0.6 0.8" fovy="55"/>

    <body name="conveyor_frame" pos="0.32 0 0">
      <geom name="conveyor_bed" class="world_visual" type="box" size="0.06 0.36 0.0175" pos="0 0 0.0175" material="conveyor_frame"/>
      <geom name="conveyor_roller_pos_y" class="world_visual" type="cylinder" size="0.02 0.06" pos="0 0.36 0.025" euler="0 1.5708 0" material="conveyor_frame"/>
      <geom name="conveyor_roller_neg_y" class="world_visual" type="cylinder" size="0.02 0.06" pos="0 -0.36 0.025" euler="0 1.5708 0" material="conveyor_frame"/>
    </body>

    <body name="belt" pos="0.32 0 0.04">
      <joint name="belt_slide" type="slide" axis="0 1 0" damping="0" frictionloss="0" armature="0"/>
      <inertial pos="0 0 0" mass="2" diaginertia="0.4 0.002 0.4"/>
      <geom name="belt_surface" class="belt" size="0.05 0.8 0.005"/>
    </body>

    <body name="object" pos="0.32 0.15 0.07">
      <freejoint name="object_free"/>
      <inertial pos="0 0 0" mass="0.05" diaginertia="1.71e-5 1.55e-5 1.18e-5"/>
      <geom name="object_box" class="object" size="0.02 0.0175 0.025"/>
      <site name="object_centre" pos="0 0 0" size="0.004" group="4"/>
    </body>

    <body name="bin_light" pos="0.48 0.12 0">
      <geom name="bin_light_floor" class="bin_wall" material="bin_light" size="0.06 0.06 0.0025" pos="0 0 0.0025"/>
      <geom name="bin_light_wall_neg_x" class="bin_wall" material="bin_light" size="0.0025 0.06 0.035" pos="-0.0575 0 0.035"/>
      <geom name="bin_light_wall_pos_x" class="bin_wall" material="bin_light" size="0.0025 0.06 0.035" pos="0.0575 0 0.035"/>
      <geom name="bin_light_wall_neg_y" class="bin_wall" material="bin_light" size="0.055 0.0025 0.035" pos="0 -0.0575 0.035"/>
      <geom name="bin_light_wall_pos_y" class="bin_wall" material="bin_light" size="0.055 0.0025 0.035" pos="0 0.0575 0.035"/>
      <site name="bin_light_centre" pos="0 0 0.005" size="0.004" group="4"/>
    </body>

    <body name="bin_heavy" pos="0.48 -0.12 0">
      <geom name="bin_heavy_floor" class="bin_wall" material="bin_heavy" size="0.06 0.06 0.0025" pos="0 0 0.0025"/>
      <geom name="bin_heavy_wall_neg_x" class="bin_wall" material="bin_heavy" size="0.0025 0.06 0.035" pos="-0.0575 0 0.035"/>
      <geom name="bin_heavy_wall_pos_x" class="bin_wall" material="bin_heavy" size="0.0025 0.06 0.035" pos="0.0575 0 0.035"/>
      <geom name="bin_heavy_wall_neg_y" class="bin_wall" material="bin_heavy" size="0.055 0.0025 0.035" pos="0 -0.0575 0.035"/>
      <geom name="bin_heavy_wall_pos_y" class="bin_wall" material="bin_heavy" size="0.055 0.0025 0.035" pos="0 0.0575 0.035"/>
      <site name="bin_heavy_centre" pos="0 0 0.005" size="0.004" group="4"/>
    </body>
  </worldbody>

  <actuator>
    <velocity name="belt_drive" joint="belt_slide" kv="2000" ctrlrange="-0.2 0.2" forcerange="-200 200"/>
  </actuator>

  <sensor>
    <contact name="object_touch_left" geom1="finger_left_pad" body2="object" data="found"/>
    <contact name="object_touch_right" geom1="finger_right_pad" body2="object" data="found"/>
  </sensor>
</mujoco>
