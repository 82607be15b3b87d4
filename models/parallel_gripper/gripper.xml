<!--
  Pneumatic parallel-jaw gripper like the Harada lab's SMC hand on NEXTAGE (bpbot hand.yaml,
  type smc_rcc): 48 mm maximum opening, fingers 25 mm long across the closing direction and
  8 mm wide along it, 66 mm long along the approach axis.
  Frame: origin = tool flange (NEXTAGE *_JOINT5 origin), +z = approach direction (towards the
  fingertips), +x = closing direction. The TCP site sits between the fingertips, 0.158 m out.
  Each finger is a slide joint along x, q = half opening (inner face at x = +-q), 0..0.024 m.
-->
<mujoco model="parallel_gripper">
  <compiler angle="radian" autolimits="true"/>

  <default>
    <default class="gripper">
      <geom type="box" contype="2" conaffinity="0" group="1" rgba="0.25 0.25 0.28 1" density="0"/>
      <site group="4" size="0.003" rgba="0 1 0 1"/>
      <default class="finger">
        <joint type="slide" range="0 0.024" armature="0.01" damping="2" solreflimit="0.004 1"/>
        <!-- Finger pads: high torsional friction and soft contact keep a wire from spinning
             or creeping out (docs/twin-physics.md §2); priority makes the pad's friction win. -->
        <geom contype="2" conaffinity="1" condim="4" priority="1" friction="1.2 0.02 0.0001"
              solref="0.004 1" solimp="0.95 0.99 0.001" rgba="0.8 0.5 0.2 1"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="base" childclass="gripper">
      <!-- tool changer 31 + flange 6 + RCC 25 + flange 5 mm, with its real-ish mass -->
      <geom name="mount" type="cylinder" size="0.03 0.0335" pos="0 0 0.0335" mass="0.35"/>
      <!-- SMC body, 25 mm along the approach axis -->
      <geom name="body" size="0.042 0.02 0.0125" pos="0 0 0.0795" mass="0.25"/>
      <site name="tcp" pos="0 0 0.158"/>
      <!-- wrist force/torque sensor frame at the flange (a Dynpick-like F/T between the tool
           changer and the wrist): it reads what the hand and its load weigh on the arm -->
      <site name="ft" pos="0 0 0"/>
      <body name="finger_left">
        <joint name="finger_left" class="finger" axis="1 0 0"/>
        <geom name="finger_left" class="finger" size="0.004 0.0125 0.033" pos="0.004 0 0.125" mass="0.03"/>
      </body>
      <body name="finger_right">
        <joint name="finger_right" class="finger" axis="-1 0 0"/>
        <geom name="finger_right" class="finger" size="0.004 0.0125 0.033" pos="-0.004 0 0.125" mass="0.03"/>
      </body>
    </body>
  </worldbody>

  <contact>
    <exclude body1="base" body2="finger_left"/>
    <exclude body1="base" body2="finger_right"/>
    <exclude body1="finger_left" body2="finger_right"/>
  </contact>

  <tendon>
    <fixed name="split">
      <joint joint="finger_left" coef="0.5"/>
      <joint joint="finger_right" coef="0.5"/>
    </fixed>
  </tendon>

  <equality>
    <!-- The two fingers are coupled, like a rack-and-pinion pneumatic gripper. -->
    <joint joint1="finger_left" joint2="finger_right" solimp="0.95 0.99 0.001" solref="0.005 1"/>
  </equality>

  <sensor>
    <force name="ft_force" site="ft"/>
    <torque name="ft_torque" site="ft"/>
  </sensor>

  <actuator>
    <!--
      Position command on the half opening [m]. Pneumatic on/off: the close target lies below the
      joint range (-0.01), so the grip force saturates at forcerange. Tendon force = 2x finger
      force, so +-40 N on the tendon gives ~20 N per finger (graspPlugin fmax 15 N, docs/cell.md §2.3).
    -->
    <position name="gripper" tendon="split" kp="4000" kv="60" ctrlrange="-0.01 0.024"
              forcerange="-40 40"/>
  </actuator>
</mujoco>
