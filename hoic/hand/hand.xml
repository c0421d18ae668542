<!--
  HOIC physical hand: a right hand of capsules (phalanges) and boxes (palm), 26 DoF.

  Hand frame (all zeros pose): +y distal (wrist -> middle finger), +z dorsal (back of the hand),
  so the palm faces -z and the thumb sits on the -x (radial) side.

  DoF (qvel order, 26): root slides x/y/z (3), root rotation as one ball joint (3), then for
  index, middle, ring, little, thumb: MCP abduction, MCP flexion, PIP, DIP (4 each).
  The root rotation is a ball joint, not three serial hinges: serial Euler hinges lock when the
  middle angle reaches +-pi/2, which a free hand turning in front of a camera does reach. A ball
  joint has no such singularity; its three position actuators (gear = local x/y/z) act on the
  rotation vector of the joint quaternion, which MuJoCo uses as the actuator length, so the PD
  target is a rotation vector (axis-angle, radians) and the pose vector stays 26 numbers.
  Its only wrap point is |rotation| = pi away from the hand frame.

  Dimensions, ranges, masses, friction and gains are those of the paper's public hand model (the
  capsule radii / half-lengths below, palm of 4 boxes of half-size .02 x .02 x .0135, palm 0.3 kg,
  phalanges 10-16 g, friction 1.0, condim 3, PD kp/kv/force limit 1/0.1/1 N m on the fingers;
  docs/hand.md), except the root's gains: 500/15.8/50 N on the slides and 20/1/5 N m on the wrist
  (the public model's 50/5 and 5/0.5, the same damping ratios): with the public gains the root is a
  1.6 Hz spring that contacts and the fingers' reactions push off its reference (docs/hand.md).

  Self-collision only between neighbouring fingers and between the thumb and each finger,
  through contype/conaffinity bits (a pair collides when ct1 & ca2 or ct2 & ca1 is non-zero):
    bit 1 = objects and the table, 2 index, 4 middle, 8 ring, 16 little, 32 thumb, 64 palm.
  Each hand geom has contype = its own bit and conaffinity = 1 | its neighbours' bits.
-->
<mujoco model="hoic_hand">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.00222222222222222" integrator="implicitfast" cone="pyramidal" gravity="0 0 -9.81"/>
  <size memory="4M"/>

  <default>
    <default class="hand">
      <geom friction="1 0.005 0.0001" condim="3" rgba="0.85 0.65 0.55 1" group="2"/>
      <joint damping="0.0" armature="0.0005" limited="true" solreflimit="0.005 1" solimplimit="0.95 0.99 0.001"/>
      <position ctrllimited="false" forcelimited="true"/>
      <default class="finger">
        <position kp="1" kv="0.1" forcerange="-1 1"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="palm" childclass="hand" gravcomp="1">
      <joint name="root_x" type="slide" axis="1 0 0" limited="false"/>
      <joint name="root_y" type="slide" axis="0 1 0" limited="false"/>
      <joint name="root_z" type="slide" axis="0 0 1" limited="false"/>
      <joint name="root_rot" type="ball" range="0 3.0"/>
      <geom name="palm_0" type="box" size=".02 .02 .0135" pos="-.02 -.02 0" mass="0.075" contype="64" conaffinity="1"/>
      <geom name="palm_1" type="box" size=".02 .02 .0135" pos=" .02 -.02 0" mass="0.075" contype="64" conaffinity="1"/>
      <geom name="palm_2" type="box" size=".02 .02 .0135" pos="-.02  .02 0" mass="0.075" contype="64" conaffinity="1"/>
      <geom name="palm_3" type="box" size=".02 .02 .0135" pos=" .02  .02 0" mass="0.075" contype="64" conaffinity="1"/>
      <site name="palm_center" pos="0 0 -.0135" size=".004"/>

      <!-- index: contype 2, neighbours middle (4) and thumb (32) -->
      <body name="index_proximal" pos="-.032 .045 0" gravcomp="1">
        <joint name="index_mcp_abd" axis="0 0 1" range="-0.4 0.3"/>
        <joint name="index_mcp_flex" axis="-1 0 0" range="-1.3 1.6"/>
        <geom name="index_proximal" type="capsule" size=".010" fromto="0 0 0 0 .0456 0" mass="0.016" contype="2" conaffinity="37"/>
        <body name="index_middle" pos="0 .0456 0" gravcomp="1">
          <joint name="index_pip" axis="-1 0 0" range="-0.1 2.0"/>
          <geom name="index_middle" type="capsule" size=".009" fromto="0 0 0 0 .0272 0" mass="0.012" contype="2" conaffinity="37"/>
          <body name="index_distal" pos="0 .0272 0" gravcomp="1">
            <joint name="index_dip" axis="-1 0 0" range="-0.1 2.0"/>
            <geom name="index_distal" type="capsule" size=".0085" fromto="0 0 0 0 .0186 0" mass="0.010" contype="2" conaffinity="37"/>
            <site name="index_tip" pos="0 .0271 0" size=".003"/>
          </body>
        </body>
      </body>

      <!-- middle: contype 4, neighbours index (2), ring (8), thumb (32) -->
      <body name="middle_proximal" pos="-.0105 .047 0" gravcomp="1">
        <joint name="middle_mcp_abd" axis="0 0 1" range="-0.4 0.3"/>
        <joint name="middle_mcp_flex" axis="-1 0 0" range="-1.3 1.6"/>
        <geom name="middle_proximal" type="capsule" size=".010" fromto="0 0 0 0 .0562 0" mass="0.016" contype="4" conaffinity="43"/>
        <body name="middle_middle" pos="0 .0562 0" gravcomp="1">
          <joint name="middle_pip" axis="-1 0 0" range="-0.1 2.0"/>
          <geom name="middle_middle" type="capsule" size=".009" fromto="0 0 0 0 .0322 0" mass="0.012" contype="4" conaffinity="43"/>
          <body name="middle_distal" pos="0 .0322 0" gravcomp="1">
            <joint name="middle_dip" axis="-1 0 0" range="-0.1 2.0"/>
            <geom name="middle_distal" type="capsule" size=".0085" fromto="0 0 0 0 .0184 0" mass="0.010" contype="4" conaffinity="43"/>
            <site name="middle_tip" pos="0 .0269 0" size=".003"/>
          </body>
        </body>
      </body>

      <!-- ring: contype 8, neighbours middle (4), little (16), thumb (32) -->
      <body name="ring_proximal" pos=".011 .045 0" gravcomp="1">
        <joint name="ring_mcp_abd" axis="0 0 1" range="-0.4 0.3"/>
        <joint name="ring_mcp_flex" axis="-1 0 0" range="-1.3 1.6"/>
        <geom name="ring_proximal" type="capsule" size=".010" fromto="0 0 0 0 .0518 0" mass="0.016" contype="8" conaffinity="61"/>
        <body name="ring_middle" pos="0 .0518 0" gravcomp="1">
          <joint name="ring_pip" axis="-1 0 0" range="-0.1 2.0"/>
          <geom name="ring_middle" type="capsule" size=".009" fromto="0 0 0 0 .0296 0" mass="0.012" contype="8" conaffinity="61"/>
          <body name="ring_distal" pos="0 .0296 0" gravcomp="1">
            <joint name="ring_dip" axis="-1 0 0" range="-0.1 2.0"/>
            <geom name="ring_distal" type="capsule" size=".0085" fromto="0 0 0 0 .0170 0" mass="0.010" contype="8" conaffinity="61"/>
            <site name="ring_tip" pos="0 .0255 0" size=".003"/>
          </body>
        </body>
      </body>

      <!-- little: contype 16, neighbours ring (8), thumb (32) -->
      <body name="little_proximal" pos=".031 .040 0" gravcomp="1">
        <joint name="little_mcp_abd" axis="0 0 1" range="-0.65 0.2"/>
        <joint name="little_mcp_flex" axis="-1 0 0" range="-1.3 1.6"/>
        <geom name="little_proximal" type="capsule" size=".008" fromto="0 0 0 0 .0378 0" mass="0.014" contype="16" conaffinity="41"/>
        <body name="little_middle" pos="0 .0378 0" gravcomp="1">
          <joint name="little_pip" axis="-1 0 0" range="-0.1 2.0"/>
          <geom name="little_middle" type="capsule" size=".007" fromto="0 0 0 0 .0224 0" mass="0.011" contype="16" conaffinity="41"/>
          <body name="little_distal" pos="0 .0224 0" gravcomp="1">
            <joint name="little_dip" axis="-1 0 0" range="-0.1 2.0"/>
            <geom name="little_distal" type="capsule" size=".006" fromto="0 0 0 0 .0154 0" mass="0.010" contype="16" conaffinity="41"/>
            <site name="little_tip" pos="0 .0214 0" size=".003"/>
          </body>
        </body>
      </body>

      <!-- thumb: contype 32, collides with every finger (2|4|8|16).
           Its base frame points radially, distally and a little palmar; flexion (about local -x)
           sweeps the tip across the palm towards the little finger. -->
      <body name="thumb_proximal" pos="-.030 -.022 -.010" xyaxes="0.2993 0.6668 0.6825 -0.6608 0.6608 -0.3558" gravcomp="1">
        <joint name="thumb_mcp_abd" axis="0 0 1" range="-0.5 0.8"/>
        <joint name="thumb_mcp_flex" axis="-1 0 0" range="-0.5 1.2"/>
        <geom name="thumb_proximal" type="capsule" size=".013" fromto="0 0 0 0 .0488 0" mass="0.016" contype="32" conaffinity="31"/>
        <body name="thumb_middle" pos="0 .0488 0" gravcomp="1">
          <joint name="thumb_pip" axis="-1 0 0" range="-0.3 1.0"/>
          <geom name="thumb_middle" type="capsule" size=".011" fromto="0 0 0 0 .0350 0" mass="0.012" contype="32" conaffinity="31"/>
          <body name="thumb_distal" pos="0 .0350 0" gravcomp="1">
            <joint name="thumb_dip" axis="-1 0 0" range="-0.3 1.5"/>
            <geom name="thumb_distal" type="capsule" size=".009" fromto="0 0 0 0 .0248 0" mass="0.010" contype="32" conaffinity="31"/>
            <site name="thumb_tip" pos="0 .0338 0" size=".003"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <!-- PD control (Eq. 3) inside MuJoCo: position actuators, target = ctrl, kv = derivative gain.
       Order = DoF order. The root rotation's three actuators act on the ball joint's rotation vector. -->
  <actuator>
    <position name="root_x" joint="root_x" class="hand" kp="500" kv="15.8" forcerange="-50 50"/>
    <position name="root_y" joint="root_y" class="hand" kp="500" kv="15.8" forcerange="-50 50"/>
    <position name="root_z" joint="root_z" class="hand" kp="500" kv="15.8" forcerange="-50 50"/>
    <position name="root_rot_x" joint="root_rot" gear="1 0 0 0 0 0" class="hand" kp="20" kv="1.0" forcerange="-5 5"/>
    <position name="root_rot_y" joint="root_rot" gear="0 1 0 0 0 0" class="hand" kp="20" kv="1.0" forcerange="-5 5"/>
    <position name="root_rot_z" joint="root_rot" gear="0 0 1 0 0 0" class="hand" kp="20" kv="1.0" forcerange="-5 5"/>
    <position name="index_mcp_abd" joint="index_mcp_abd" class="finger"/>
    <position name="index_mcp_flex" joint="index_mcp_flex" class="finger"/>
    <position name="index_pip" joint="index_pip" class="finger"/>
    <position name="index_dip" joint="index_dip" class="finger"/>
    <position name="middle_mcp_abd" joint="middle_mcp_abd" class="finger"/>
    <position name="middle_mcp_flex" joint="middle_mcp_flex" class="finger"/>
    <position name="middle_pip" joint="middle_pip" class="finger"/>
    <position name="middle_dip" joint="middle_dip" class="finger"/>
    <position name="ring_mcp_abd" joint="ring_mcp_abd" class="finger"/>
    <position name="ring_mcp_flex" joint="ring_mcp_flex" class="finger"/>
    <position name="ring_pip" joint="ring_pip" class="finger"/>
    <position name="ring_dip" joint="ring_dip" class="finger"/>
    <position name="little_mcp_abd" joint="little_mcp_abd" class="finger"/>
    <position name="little_mcp_flex" joint="little_mcp_flex" class="finger"/>
    <position name="little_pip" joint="little_pip" class="finger"/>
    <position name="little_dip" joint="little_dip" class="finger"/>
    <position name="thumb_mcp_abd" joint="thumb_mcp_abd" class="finger"/>
    <position name="thumb_mcp_flex" joint="thumb_mcp_flex" class="finger"/>
    <position name="thumb_pip" joint="thumb_pip" class="finger"/>
    <position name="thumb_dip" joint="thumb_dip" class="finger"/>
  </actuator>
</mujoco>
