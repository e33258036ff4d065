<!--
  ARX-R5-like 6-DoF arm with a two-finger parallel gripper, built from primitives.

  Kinematics and masses follow the public R5 URDF (docs/robot.md). The servo stack is
  MuJoCo-native. Each arm joint's drive is a `dcmotor` (one state, its torque lag): its on-board
  position loop (kp, kd), the torque limit (saturation), and the driver's velocity limit as a
  torque-speed envelope. With motorconst 1 the controller's Vmax clamp reads as a speed: the
  drive delivers the loop's torque while |speed| < limit - knee, falls linearly to zero at the
  limit and brakes beyond it (slope = torque limit / knee, resistance = knee / torque limit,
  knee 1 rad/s), as a cascaded position/velocity drive saturating its velocity loop does
  (Damiao's position-velocity mode caps speed this way). The limits are the SDK's rated joint
  speeds (4, 4, 4.5, 4.5, 5, 5) rad/s, the same ones the Rust stack rate-limits the targets to.
  The drive's torque follows its command with a 1 ms first-order lag (inductance timeconst, the
  order of such a motor winding's L/R). Knee and lag are also what a 2 ms physics step needs to
  hold the limit on the wrist's small inertia: a narrower knee or no lag chatters between 0
  and 9 rad/s; docs/robot.md gives the sweep.
  Motors (arx5-sdk's L5 configuration, which R5 users run): Damiao DM-J4340 on joints 1-3
  (40:1), DM-J4310 on joints 4-6 (10:1). Armature is the rotor inertia reflected through the
  gearbox (ratio squared): 2.0e-5 x 40^2 = 0.032 and 1.8e-5 x 10^2 = 0.0018 kg m^2; damping is
  the gearbox's viscous loss, an estimate scaled with the ratio squared (0.05, 0.005 N m s/rad);
  frictionloss 0.3 N m follows Menagerie's ARX L5. Gravity compensation is routed through the
  actuators (body gravcomp + joint actuatorgravcomp) and command transport latency through
  actuator delay (nsample/delay). The env rewrites gains, gravcomp scale and delay at
  construction from its keyword arguments; the values here are the defaults.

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
      <joint frictionloss="0.3" actuatorgravcomp="true"/>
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
        <!-- resistance is set per joint (actuator section); 1 is a placeholder. -->
        <dcmotor input="pos" motorconst="1" resistance="1" inductance="0 0.001" nsample="96" delay="0.0"/>
      </default>
      <!-- Reflected rotor inertia (rotor inertia x gear ratio squared) and gearbox viscous
           loss, per motor (header). -->
      <default class="j4340">
        <joint armature="0.032" damping="0.05"/>
      </default>
      <default class="j4310">
        <joint armature="0.0018" damping="0.005"/>
      </default>
      <default class="finger">
        <!-- Stiff travel limits (MuJoCo's default 20 ms limit time constant let a finger struck
             at speed slide 4 cm past its end stop): the slides stay within about 6 mm of
             0..0.044 under any command (benchmarks/soak.py). -->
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
        <joint name="joint1" class="j4340" axis="0 0 1" range="-2.618 2.618"/>
        <geom name="link1_visual" class="visual" size="0.032" fromto="0 0 0 0.02 0 0.047"/>
        <body name="link2" pos="0.02 0 0.047" gravcomp="0.9">
          <inertial pos="-0.132 0 0" mass="1.2" diaginertia="0.0006 0.0075 0.0075"/>
          <joint name="joint2" class="j4340" axis="0 1 0" range="0 3.14"/>
          <geom name="link2_visual" class="visual" size="0.03" fromto="0 0 0 -0.264 0 0"/>
          <geom name="link2_collision" class="collision" size="0.028" fromto="-0.03 0 0 -0.234 0 0"/>
          <body name="link3" pos="-0.264 0 0" euler="-3.1416 0 0" gravcomp="0.9">
            <inertial pos="0.12 0 -0.03" mass="0.84" diaginertia="0.0004 0.0047 0.0047"/>
            <joint name="joint3" class="j4340" axis="0 1 0" range="0 3.14"/>
            <geom name="link3_visual" class="visual" size="0.025" fromto="0 0 0 0.245 0 -0.06"/>
            <geom name="link3_collision" class="collision" size="0.022" fromto="0.04 0 -0.01 0.215 0 -0.053"/>
            <body name="link4" pos="0.245 0 -0.06" gravcomp="0.9">
              <inertial pos="0.035 0 -0.042" mass="0.124" diaginertia="0.00012 0.00012 0.00004"/>
              <joint name="joint4" class="j4310" axis="0 1 0" range="-1.57 1.57"/>
              <geom name="link4_visual" class="visual" size="0.022" fromto="0 0 0 0.0702 0 -0.0834"/>
              <body name="link5" pos="0.0702 0 -0.0834" gravcomp="0.9">
                <inertial pos="0.0126 0 0.042" mass="0.636" diaginertia="0.0006 0.0006 0.0003"/>
                <joint name="joint5" class="j4310" axis="0 0 1" range="-1.57 1.57"/>
                <geom name="link5_visual" class="visual" size="0.026" fromto="0 0 0 0.0253 0 0.0834"/>
                <geom name="link5_collision" class="collision" size="0.024" fromto="0 0 0.01 0.0253 0 0.0734"/>
                <body name="link6" pos="0.0253 0 0.0834" euler="3.1416 0 0" gravcomp="0.9">
                  <inertial pos="0.035 0 0" mass="0.441" diaginertia="0.0004 0.0005 0.0005"/>
                  <joint name="joint6" class="j4310" axis="1 0 0" range="-1.57 1.57"/>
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
    <!-- controller = "kp ki kd slewmax Imax Vmax": the position loop's kp (N m/rad) and kd
         (N m s/rad) and, with motorconst 1, Vmax = the velocity limit (rad/s); resistance =
         knee / torque limit with knee 1 rad/s; saturation = the torque limit (N m). -->
    <dcmotor class="arm_joint" name="joint1" joint="joint1" ctrlrange="-2.618 2.618" saturation="30" resistance="0.0333333" controller="95 0 3 0 0 4.0"/>
    <dcmotor class="arm_joint" name="joint2" joint="joint2" ctrlrange="0 3.14" saturation="40" resistance="0.025" controller="247 0 10 0 0 4.0"/>
    <dcmotor class="arm_joint" name="joint3" joint="joint3" ctrlrange="0 3.14" saturation="30" resistance="0.0333333" controller="144 0 6 0 0 4.5"/>
    <dcmotor class="arm_joint" name="joint4" joint="joint4" ctrlrange="-1.57 1.57" saturation="15" resistance="0.0666667" controller="33 0 1.2 0 0 4.5"/>
    <dcmotor class="arm_joint" name="joint5" joint="joint5" ctrlrange="-1.57 1.57" saturation="10" resistance="0.1" controller="26 0 1 0 0 5.0"/>
    <dcmotor class="arm_joint" name="joint6" joint="joint6" ctrlrange="-1.57 1.57" saturation="10" resistance="0.1" controller="9 0 0.5 0 0 5.0"/>
    <position class="finger" name="finger_left" joint="finger_left"/>
    <position class="finger" name="finger_right" joint="finger_right"/>
  </actuator>

  <sensor>
    <!-- Net contact wrench on the gripper (link6 and both fingers) from everything else. -->
    <contact name="tcp_contact" subtree1="link6" reduce="netforce" data="found force torque pos"/>
  </sensor>
</mujoco>
