<!--
  Shared fixtures of the plug tasks: a socket block whose faceplate has two square holes, and a
  holder in which the plug starts. Both are mocap bodies so that the env can randomise their
  positions in place at reset.

  Socket: faceplate top at z = 0.06 m, holes 5 mm square (prongs are 4 mm: 0.5 mm clearance per
  side), 20 mm deep, centres at x = +-6 mm in the socket frame. The "hole_marker" geoms are a
  visual-only ring around the holes that a camera can see unless the plug covers it.
-->
<mujoco model="plug fixtures">
  <default>
    <default class="socket">
      <geom type="box" contype="1" conaffinity="3" condim="4" friction="0.3 0.01 0.001"
            solref="0.003 1" solimp="0.95 0.99 0.0005" rgba="0.92 0.92 0.9 1"/>
    </default>
    <default class="marker">
      <geom type="box" contype="0" conaffinity="0" group="2" rgba="0.9 0.1 0.1 1"/>
    </default>
  </default>

  <worldbody>
    <body name="socket" mocap="true" pos="0.32 -0.08 0">
      <geom name="socket_floor" class="socket" size="0.03 0.025 0.02" pos="0 0 0.02"/>
      <geom name="socket_side_neg_y" class="socket" size="0.03 0.01125 0.01" pos="0 -0.01375 0.05"/>
      <geom name="socket_side_pos_y" class="socket" size="0.03 0.01125 0.01" pos="0 0.01375 0.05"/>
      <geom name="socket_divider" class="socket" size="0.0035 0.0025 0.01" pos="0 0 0.05"/>
      <geom name="socket_end_neg_x" class="socket" size="0.01075 0.0025 0.01" pos="-0.01925 0 0.05"/>
      <geom name="socket_end_pos_x" class="socket" size="0.01075 0.0025 0.01" pos="0.01925 0 0.05"/>
      <geom name="hole_marker_neg_y" class="marker" size="0.022 0.002 0.0002" pos="0 -0.012 0.0601"/>
      <geom name="hole_marker_pos_y" class="marker" size="0.022 0.002 0.0002" pos="0 0.012 0.0601"/>
      <geom name="hole_marker_neg_x" class="marker" size="0.002 0.01 0.0002" pos="-0.02 0 0.0601"/>
      <geom name="hole_marker_pos_x" class="marker" size="0.002 0.01 0.0002" pos="0.02 0 0.0601"/>
      <site name="hole_neg_x" pos="-0.006 0 0.06" size="0.002" group="4"/>
      <site name="hole_pos_x" pos="0.006 0 0.06" size="0.002" group="4"/>
    </body>

    <body name="plug_holder" mocap="true" pos="0.28 0.10 0">
      <geom name="holder_rail_neg_y" class="world" type="box" size="0.025 0.01 0.015" pos="0 -0.015 0.015" rgba="0.3 0.4 0.6 1"/>
      <geom name="holder_rail_pos_y" class="world" type="box" size="0.025 0.01 0.015" pos="0 0.015 0.015" rgba="0.3 0.4 0.6 1"/>
    </body>
  </worldbody>
</mujoco>
