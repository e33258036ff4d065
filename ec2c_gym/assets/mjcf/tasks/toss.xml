<!--
  EC2C-Toss: grasp a small cube from the table and throw it into a bin beyond the arm's reach.

  Cube: 40 mm, 60 g (the env sets its mass from ``object_mass``), a free body that starts on the
  table. Bin: a mocap body (the env places it at reset), inner 0.22 x 0.22 m, walls 0.07 m high
  and 15 mm thick, floor 10 mm thick; nominal centre 0.95 m in front of the base. The arm's
  reach is about 0.70 m from the shoulder, so the bin's near wall (about 0.83 m) cannot be
  reached: the cube must fly. Wall thickness vs speed: the cube leaves the hand at 1.5-1.9 m/s
  and hits the bin at under 3 m/s, i.e. under 6.5 mm per 480 Hz physics step, less than the
  15 mm walls and the 40 mm cube, so no contact can be stepped over.

  The table plane collides everywhere (a MuJoCo plane is infinite); "bin_stand" is a visual
  extension of the table top under the bin.
-->
<mujoco model="toss">
  <include file="../arx_r5/scene.xml"/>

  <default>
    <default class="bin">
      <geom type="box" contype="1" conaffinity="3" condim="4" friction="0.8 0.02 0.001"
            solref="0.004 1" rgba="0.25 0.45 0.3 1"/>
    </default>
    <default class="toss_object">
      <geom type="box" contype="1" conaffinity="3" condim="4" friction="0.9 0.02 0.001"
            solref="0.004 1" density="0" rgba="0.85 0.35 0.15 1"/>
    </default>
  </default>

  <worldbody>
    <!-- The whole throw from the side: the arm, the flight and the bin (the scene's overview
         camera stands where the bin is). -->
    <camera name="toss_overview" pos="0.5 -1.2 0.8" xyaxes="1 0 0 0 0.6 0.8" fovy="50"/>
    <body name="toss_cube" pos="0.28 -0.10 0.02">
      <freejoint name="toss_cube_free"/>
      <inertial pos="0 0 0" mass="0.06" diaginertia="0.000016 0.000016 0.000016"/>
      <geom name="toss_cube_geom" class="toss_object" size="0.02 0.02 0.02"/>
    </body>

    <body name="bin" mocap="true" pos="0.95 0 0">
      <geom name="bin_stand" class="world_visual" type="box" size="0.2 0.2 0.0005" pos="0 0 -0.0006" rgba="0.5 0.45 0.4 1"/>
      <geom name="bin_floor" class="bin" size="0.125 0.125 0.005" pos="0 0 0.005"/>
      <geom name="bin_wall_near" class="bin" size="0.0075 0.125 0.035" pos="-0.1175 0 0.045"/>
      <geom name="bin_wall_far" class="bin" size="0.0075 0.125 0.035" pos="0.1175 0 0.045"/>
      <geom name="bin_wall_neg_y" class="bin" size="0.11 0.0075 0.035" pos="0 -0.1175 0.045"/>
      <geom name="bin_wall_pos_y" class="bin" size="0.11 0.0075 0.035" pos="0 0.1175 0.045"/>
      <site name="bin_centre" pos="0 0 0.01" size="0.005" group="4"/>
    </body>
  </worldbody>

  <sensor>
    <contact name="cube_touch_left" geom1="finger_left_pad" body2="toss_cube" data="found"/>
    <contact name="cube_touch_right" geom1="finger_right_pad" body2="toss_cube" data="found"/>
  </sensor>
</mujoco>
