<!--
  EC2C-Microwave: bimanual. Press the stiff button that unlatches the door, put the object
  inside, close the door until it latches again.

  Microwave (fixed to the table): cavity x 0.37 .. 0.57, y -0.12 .. 0.12, z 0.02 .. 0.22 m in the
  world frame, open to -x. Door: a 24 cm leaf hinged about the vertical axis at its left edge
  (x 0.35, y +0.12); a hinge spring (stiffness 0.4 N m/rad towards 1.3 rad) swings it open once
  unlatched. Latch: the equality constraint "door_latch" holds the hinge at 0; the env releases
  it when the button is pressed past its trigger depth and engages it again when the door is
  pushed back shut. Button: a 24 mm cap on the control panel right of the door, a slide joint
  into the panel with a preloaded spring (1200 N/m, 3 N preload): it triggers at 5.5 mm, that is
  about 10 N.
-->
<mujoco model="microwave">
  <!-- Two arms, each in its own base frame (no common calibration, as in the paper's setup):
       the robot file attached twice, names prefixed "left/" and "right/", bases at
       y = +-0.25 m facing +x. (The model asset must live in the top-level file: MuJoCo resolves
       its path against this file's folder.) -->
  <compiler angle="radian" autolimits="true"/>
  <include file="../arx_r5/table.xml"/>

  <statistic center="0.3 0 0.15" extent="0.9"/>

  <asset>
    <model name="arx_r5" file="../arx_r5/arx_r5.xml"/>
  </asset>

  <default>
    <default class="oven">
      <geom type="box" contype="1" conaffinity="3" condim="4" friction="0.6 0.02 0.001"
            solref="0.004 1" rgba="0.85 0.85 0.88 1"/>
    </default>
  </default>

  <worldbody>
    <camera name="overview" pos="-0.55 0.0 0.75" xyaxes="0 -1 0 0.6 0 0.8" fovy="55"/>
    <camera name="side" pos="0.35 -0.95 0.35" xyaxes="1 0 0 0 0.3 0.954" fovy="50"/>
    <!-- First-person view between and behind the two bases. -->
    <camera name="head" pos="-0.2 0 0.7" xyaxes="0 -1 0 0.77 0 0.64" fovy="60"/>
    <frame name="left_mount" pos="0 0.25 0">
      <attach model="arx_r5" body="base" prefix="left/"/>
    </frame>
    <frame name="right_mount" pos="0 -0.25 0">
      <attach model="arx_r5" body="base" prefix="right/"/>
    </frame>

    <body name="microwave" pos="0.05 0 0">
      <geom name="oven_floor" class="oven" size="0.11 0.14 0.01" pos="0.425 0 0.01"/>
      <geom name="oven_top" class="oven" size="0.11 0.14 0.01" pos="0.425 0 0.23"/>
      <geom name="oven_back" class="oven" size="0.01 0.14 0.12" pos="0.53 0 0.12"/>
      <geom name="oven_left" class="oven" size="0.11 0.01 0.12" pos="0.425 0.13 0.12"/>
      <geom name="oven_right" class="oven" size="0.11 0.01 0.12" pos="0.425 -0.13 0.12"/>
      <geom name="oven_panel" class="oven" size="0.11 0.05 0.12" pos="0.425 -0.19 0.12" rgba="0.3 0.3 0.32 1"/>
      <site name="cavity" pos="0.42 0 0.12" size="0.1 0.12 0.1" type="box" group="4" rgba="0 1 0 0.1"/>
      <body name="button" pos="0.315 -0.19 0.12">
        <joint name="button_slide" type="slide" axis="1 0 0" range="0 0.008" stiffness="1200"
               springref="-0.0025" damping="10" armature="0.01" solreflimit="-20000 -100"/>
        <geom name="button_cap" class="oven" type="cylinder" size="0.012 0.01" euler="0 1.5708 0"
              mass="0.01" rgba="0.9 0.2 0.2 1"/>
      </body>
      <body name="door" pos="0.30 0.12 0.12">
        <joint name="door_hinge" type="hinge" axis="0 0 -1" range="0 1.45" stiffness="0.4" solreflimit="-2000 -40"
               springref="1.3" damping="0.15" armature="0.002"/>
        <geom name="door_leaf" class="oven" size="0.008 0.12 0.11" pos="-0.008 -0.12 0"
              mass="0.4" rgba="0.2 0.2 0.25 0.9"/>
        <geom name="door_handle" class="oven" size="0.012 0.01 0.04" pos="-0.026 -0.21 0"
              mass="0.02" rgba="0.7 0.7 0.7 1"/>
        <site name="door_push" pos="-0.016 -0.19 0" size="0.005" group="4"/>
      </body>
    </body>

    <body name="object" pos="0.22 -0.33 0.025">
      <freejoint name="object_free"/>
      <geom name="object_geom" class="world" type="box" size="0.015 0.015 0.025" mass="0.06"
            rgba="0.2 0.6 0.3 1"/>
    </body>
  </worldbody>

  <equality>
    <joint name="door_latch" joint1="door_hinge" polycoef="0 0 0 0 0" solref="0.005 1"/>
  </equality>

  <contact>
    <!-- The button cap slides in a bore of the panel. -->
    <exclude name="button_in_panel" body1="microwave" body2="button"/>
    <exclude name="door_in_frame" body1="microwave" body2="door"/>
  </contact>

  <keyframe>
    <!-- home: each TCP 0.25 m ahead of its base, 0.15 m up, pointing down. -->
    <key name="home" qpos="0 1.4955 1.1175 -1.1928 0 0 0.02 0.02 0 1.4955 1.1175 -1.1928 0 0 0.02 0.02"
         ctrl="0 1.4955 1.1175 -1.1928 0 0 0.02 0.02 0 1.4955 1.1175 -1.1928 0 0 0.02 0.02"/>
  </keyframe>

  <sensor>
    <contact name="object_touch_left" geom1="right/finger_left_pad" body2="object" data="found"/>
    <contact name="object_touch_right" geom1="right/finger_right_pad" body2="object" data="found"/>
  </sensor>
</mujoco>
