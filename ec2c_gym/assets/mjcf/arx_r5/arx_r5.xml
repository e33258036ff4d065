<!--
  ARX-R5-like 6-DoF arm with a two-finger parallel gripper, built from primitives.

  Kinematics and masses follow the public R5 URDF (DESIGN.md section 3). The servo stack is
  MuJoCo-native: position actuators (kp, kv), torque limits (forcerange), gravity compensation
  routed through the actuators (body gravcomp + joint actuatorgravcomp) and command transport
  latency through actuator delay (nsample/delay). The env rewrites gains, gravcomp scale and
  delay at construction from its keyword arguments; the values here are the defaults.

  Tool centre point: site "tcp" at (0.0866, 0, 0) in link6. Its frame is chosen so that the
  identity orientation is a top-down grasp: z points back up the wrist (opposite the approach
  direction), y along the finger opening, x completes the frame. This keeps the usual task
  poses far from the roll-pitch-yaw singularity (pitch = +-pi/2) and from the roll wrap at pi.

  Gripper: each finger is a slide joint whose pad inner face lies on the tool centre line at
  q = 0, so the measured width is the sum of the two slides (0 .. 0.088 m). The clamping force
  comes from commanding a width narrower than the object: kp 1000 N/m per finger, saturating
  at 10 N.
-->
<mujoco model="arx_r5">
  <compiler angle="radian" autolimits="true"/>

  <default>
    <default class="arx_r5">
      <joint armature="0.01" frictionloss="0.3" damping="0.05" actuatorgravcomp="true"/>
      <site group="4" rgba="1 0 0 0.5" size="0.004"/>
      <default class="visual">
        <geom type="capsule" contype="0" conaffinity="0" group="2" density="0" rgba="0.2 0.2 0.22 1"/>
      </default>
      <default class="collision">
        <geom type="capsule" group="3" contype="2" conaffinity="1" density="0" condim="4"
              friction="0.8 0.02 0.001" solref="0.004 1" rgba="0.5 0.3 0.3 0.3"/>
        <default class="pad">
          <geom type="box" condim="4" friction="1.2 0.02 0.002" solref="0.004 1" solimp="0.95 0.99 0.001"/>
        </default>
      </default>
      <default class="arm_joint">
        <position inheritrange="1" nsample="96" delay="0.0"/>
      </default>
      <default class="finger">
        <!-- Stiff travel limits (MuJoCo's default 20 ms limit time constant let a finger struck
             at speed slide 4 cm past its end stop): the slides stay within about 6 mm of
             0..0.044 under any command (scripts/soak.py). -->
        <joint type="slide" range="0 0.044" armature="0.02" frictionloss="0.2" damping="2"
               solreflimit="0.005 1" solimplimit="0.95 0.99 0.001"/>
        <position kp="1000" kv="20" forcerange="-10 10" ctrlrange="0 0.044" nsample="96" delay="0.0"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="base" childclass="arx_r5">
      <inertial pos="0 0 0.025" mass="0.42" diaginertia="0.0006 0.0006 0.0005"/>
      <geom name="base_visual" class="visual" type="cylinder" size="0.05 0.028" pos="0 0 0.028"/>
      <geom name="base_collision" class="collision" type="cylinder" size="0.05 0.028" pos="0 0 0.028"/>
      <camera name="head" pos="-0.15 0 0.75" xyaxes="0 -1 0 0.857 0 0.514" fovy="60"/>
      <body name="link1" pos="0 0 0.0565" gravcomp="0.9">
        <inertial pos="0.01 0 0.025" mass="0.097" diaginertia="0.00008 0.00008 0.00005"/>
        <joint name="joint1" axis="0 0 1" range="-2.618 2.618"/>
        <geom name="link1_visual" class="visual" size="0.032" fromto="0 0 0 0.02 0 0.047"/>
        <body name="link2" pos="0.02 0 0.047" gravcomp="0.9">
          <inertial pos="-0.132 0 0" mass="1.2" diaginertia="0.0006 0.0075 0.0075"/>
          <joint name="joint2" axis="0 1 0" range="0 3.14"/>
          <geom name="link2_visual" class="visual" size="0.03" fromto="0 0 0 -0.264 0 0"/>
          <geom name="link2_collision" class="collision" size="0.028" fromto="-0.03 0 0 -0.234 0 0"/>
          <body name="link3" pos="-0.264 0 0" euler="-3.1416 0 0" gravcomp="0.9">
            <inertial pos="0.12 0 -0.03" mass="0.84" diaginertia="0.0004 0.0047 0.0047"/>
            <joint name="joint3" axis="0 1 0" range="0 3.14"/>
            <geom name="link3_visual" class="visual" size="0.025" fromto="0 0 0 0.245 0 -0.06"/>
            <geom name="link3_collision" class="collision" size="0.022" fromto="0.04 0 -0.01 0.215 0 -0.053"/>
            <body name="link4" pos="0.245 0 -0.06" gravcomp="0.9">
              <inertial pos="0.035 0 -0.042" mass="0.124" diaginertia="0.00012 0.00012 0.00004"/>
              <joint name="joint4" axis="0 1 0" range="-1.57 1.57"/>
              <geom name="link4_visual" class="visual" size="0.022" fromto="0 0 0 0.0702 0 -0.0834"/>
              <body name="link5" pos="0.0702 0 -0.0834" gravcomp="0.9">
                <inertial pos="0.0126 0 0.042" mass="0.636" diaginertia="0.0006 0.0006 0.0003"/>
                <joint name="joint5" axis="0 0 1" range="-1.57 1.57"/>
                <geom name="link5_visual" class="visual" size="0.026" fromto="0 0 0 0.0253 0 0.0834"/>
                <geom name="link5_collision" class="collision" size="0.024" fromto="0 0 0.01 0.0253 0 0.0734"/>
                <body name="link6" pos="0.0253 0 0.0834" euler="3.1416 0 0" gravcomp="0.9">
                  <inertial pos="0.035 0 0" mass="0.441" diaginertia="0.0004 0.0005 0.0005"/>
                  <joint name="joint6" axis="1 0 0" range="-1.57 1.57"/>
                  <geom name="link6_visual" class="visual" type="box" size="0.025 0.045 0.02" pos="0.035 0 0"/>
                  <geom name="link6_collision" class="collision" type="box" size="0.025 0.045 0.02" pos="0.035 0 0"/>
                  <site name="tcp" pos="0.0866 0 0" xyaxes="0 0 1 0 1 0"/>
                  <body name="payload" pos="0.03 0 0.035">
                    <!-- Unmodelled payload: the env sets its mass (payload_mass, kg); gravcomp 0 so
                         gravity compensation does not know it. -->
                    <inertial pos="0 0 0" mass="1e-6" diaginertia="1e-9 1e-9 1e-9"/>
                    <geom name="payload_visual" class="visual" type="cylinder" size="0.02 0.012" rgba="0.8 0.5 0.1 0"/>
                  </body>
                  <camera name="wrist" pos="0.07 0 0.06" xyaxes="0 1 0 -0.783 0 -0.622" fovy="80"/>
                  <body name="link7" pos="0.0866 0 0" gravcomp="0.9">
                    <inertial pos="0 0.006 0" mass="0.065" diaginertia="0.00002 0.00002 0.00002"/>
                    <joint name="finger_left" class="finger" axis="0 1 0"/>
                    <geom name="finger_left_visual" class="visual" type="box" size="0.025 0.005 0.011" pos="-0.006 0.005 0" rgba="0.8 0.8 0.82 1"/>
                    <geom name="finger_left_pad" class="pad" size="0.025 0.005 0.011" pos="-0.006 0.005 0"/>
                  </body>
                  <body name="link8" pos="0.0866 0 0" gravcomp="0.9">
                    <inertial pos="0 -0.006 0" mass="0.065" diaginertia="0.00002 0.00002 0.00002"/>
                    <joint name="finger_right" class="finger" axis="0 -1 0"/>
                    <geom name="finger_right_visual" class="visual" type="box" size="0.025 0.005 0.011" pos="-0.006 -0.005 0" rgba="0.8 0.8 0.82 1"/>
                    <geom name="finger_right_pad" class="pad" size="0.025 0.005 0.011" pos="-0.006 -0.005 0"/>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <position class="arm_joint" name="joint1" joint="joint1" kp="95" kv="3" forcerange="-30 30"/>
    <position class="arm_joint" name="joint2" joint="joint2" kp="247" kv="10" forcerange="-40 40"/>
    <position class="arm_joint" name="joint3" joint="joint3" kp="144" kv="6" forcerange="-30 30"/>
    <position class="arm_joint" name="joint4" joint="joint4" kp="33" kv="1.2" forcerange="-15 15"/>
    <position class="arm_joint" name="joint5" joint="joint5" kp="26" kv="1" forcerange="-10 10"/>
    <position class="arm_joint" name="joint6" joint="joint6" kp="9" kv="0.5" forcerange="-10 10"/>
    <position class="finger" name="finger_left" joint="finger_left"/>
    <position class="finger" name="finger_right" joint="finger_right"/>
  </actuator>

  <sensor>
    <!-- Net contact wrench on the gripper (link6 and both fingers) from everything else. -->
    <contact name="tcp_contact" subtree1="link6" reduce="netforce" data="found force torque pos"/>
  </sensor>
</mujoco>
