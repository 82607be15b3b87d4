<!--
  Kawada NEXTAGE OPEN (NX01C), written by hand from the joint table of Kawada's OpenHRP model
  (main.wrl; offsets equal tork-a/rtmros_nextage NextageOpen.urdf). See README.md in this folder.
  Geometry: primitives sized from the axis-aligned bounding boxes of the Kawada meshes in each
  link frame (docs/cell.md §1.5): boxes for the body, head and flange; for the arm links, capsules
  along the box's long (z) axis with the radius of its narrower half-width and the box's full
  length, since boxes around rounded links made the elbow "hit" the bin wall in poses the real
  robot reaches. Kawada's meshes are not used or converted (licence forbids derivatives).
  Frame: WAIST at (0, 0, 0.97) above the floor, x forward, y to the robot's left, z up.
-->
<mujoco model="nextage">
  <compiler angle="radian" autolimits="true"/>

  <default>
    <default class="nextage">
      <joint type="hinge" damping="0.5"/>
      <geom type="box" contype="2" conaffinity="0" condim="3" group="1" rgba="0.85 0.85 0.88 1"
            density="0" friction="0.8 0.005 0.0001"/>
      <site group="4" rgba="1 0 0 1" size="0.005"/>
      <!--
        Gains: the real robot is stiffly position-servoed at 200 Hz (hrpsys write_command_angles)
        through harmonic drives. armature models the reflected rotor inertia (J_rotor * N^2,
        about 1e-5 kg m^2 * 120^2 = 0.14 kg m^2 for an 80 W motor; the VRML's rotorInertia 0.5
        is a placeholder), which also keeps kp stable at dt = 2 ms (omega * dt < 0.5).
        kv is about critical damping. The sim driver adds velocity and inertia feed-forward
        (ctrl = q + (kv qd + M_ii qdd) / kp) and gravcomp is on, so a ruckig trajectory is
        tracked within ~1 mrad (tests/test_sim_driver.py).
      -->
      <default class="torso">
        <joint armature="0.5" damping="2"/>
        <position kp="15000" kv="250" forcerange="-400 400"/>
      </default>
      <default class="head">
        <joint armature="0.05"/>
        <position kp="1500" kv="18" forcerange="-50 50"/>
      </default>
      <default class="arm_large">
        <joint armature="0.2"/>
        <position kp="10000" kv="110" forcerange="-400 400"/>
      </default>
      <default class="arm_small">
        <joint armature="0.1"/>
        <position kp="5000" kv="45" forcerange="-200 200"/>
      </default>
      <default class="stand">
        <geom rgba="0.35 0.37 0.4 1"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="WAIST" pos="0 0 0.97" childclass="nextage">
      <geom name="WAIST_column" pos="-5e-05 0.0002 0.1148" size="0.06295 0.0628 0.1148"/>
      <geom name="WAIST_stand" class="stand" pos="-0.1829 0 -0.485" size="0.2937 0.2939 0.485"/>
      <body name="CHEST_JOINT0_Link" gravcomp="1">
        <!-- VRML gives mass 0 here; URDF's 3.0 kg is used with the VRML COM/inertia. -->
        <inertial pos="-0.00493378 -0.00097682 0.344052" mass="3.0"
                  fullinertia="0.0639575 0.0310845 0.0501107 -0.00022833 0.00011172 6.48e-05"/>
        <joint name="CHEST_JOINT0" class="torso" axis="0 0 1" range="-2.84489 2.84489"/>
        <geom name="CHEST_body" pos="-0.05095 0.00045 0.39175" size="0.13585 0.22215 0.16215"/>

        <body name="HEAD_JOINT0_Link" pos="0 0 0.5695" gravcomp="1">
          <inertial pos="-2.292e-05 0.00547848 -0.00784016" mass="0.317929"
                    fullinertia="0.00027682 0.00013009 0.00020954 3e-08 -3.3e-07 -1.092e-05"/>
          <joint name="HEAD_JOINT0" class="head" axis="0 0 1" range="-1.22173 1.22173"/>
          <geom name="HEAD_neck" pos="-0.0125 0.007 -0.00225" size="0.0415 0.036 0.02525"/>
          <body name="HEAD_JOINT1_Link" gravcomp="1">
            <inertial pos="5.02e-06 -0.0166777 0.0163153" mass="0.0808593"
                      fullinertia="8.07e-05 3.025e-05 6.637e-05 -3e-08 0 -1.277e-05"/>
            <joint name="HEAD_JOINT1" class="head" axis="0 1 0" range="-0.34907 1.22173"/>
            <geom name="HEAD_head" pos="-0.03535 0 0.08395" size="0.11925 0.1091 0.10395"/>
          </body>
        </body>

        <!-- Left arm. J0 frame rolled -15 deg about x. -->
        <body name="LARM_JOINT0_Link" pos="0 0.145 0.370296" euler="-0.261799 0 0" gravcomp="1">
          <inertial pos="-0.00226388 -0.00521383 0.0156081" mass="1.32626"
                    fullinertia="0.00207537 0.00240295 0.00141912 0.00011276 8.927e-05 -4.57e-05"/>
          <joint name="LARM_JOINT0" class="arm_large" axis="0 0 1" range="-1.53589 1.53589"/>
          <geom name="LARM_shoulder" type="capsule" size="0.04335" fromto="-0.00135 0.0074 -0.01805 -0.00135 0.0074 0.05125"/>
          <body name="LARM_JOINT1_Link" gravcomp="1">
            <inertial pos="-5.236e-05 0.0583134 -0.107061" mass="1.14898"
                      fullinertia="0.0154168 0.0147117 0.00126575 9.7e-07 3.52e-06 0.00213705"/>
            <joint name="LARM_JOINT1" class="arm_large" axis="0 1 0" range="-2.44346 1.0472"/>
            <geom name="LARM_upperarm" type="capsule" size="0.05865" fromto="-0.02235 0.11475 -0.22635 -0.02235 0.11475 -0.02265"/>
            <body name="LARM_JOINT2_Link" pos="0 0.095 -0.25" gravcomp="1">
              <inertial pos="-2.254e-05 0.00167107 -0.0715116" mass="0.577518"
                        fullinertia="0.00143966 0.00141763 0.0001972 -3e-07 1.2e-06 -7.596e-05"/>
              <joint name="LARM_JOINT2" class="arm_large" axis="0 1 0" range="-2.75762 0"/>
              <geom name="LARM_elbow" type="capsule" size="0.0519" fromto="-0.017 0.0214 -0.1011 -0.017 0.0214 -0.0172"/>
              <body name="LARM_JOINT3_Link" pos="-0.03 0 0" gravcomp="1">
                <inertial pos="-1.788e-05 -0.00395812 -0.202731" mass="0.457418"
                          fullinertia="0.00069205 0.00068903 0.00013509 3e-08 5.2e-07 -1.915e-05"/>
                <joint name="LARM_JOINT3" class="arm_small" axis="0 0 1" range="-1.8326 2.87979"/>
                <geom name="LARM_forearm" type="capsule" size="0.03595" fromto="-5e-05 0.01325 -0.22225 -5e-05 0.01325 -0.17595"/>
                <body name="LARM_JOINT4_Link" pos="0 0 -0.235" gravcomp="1">
                  <inertial pos="0.00243131 0.00379733 -0.0577036" mass="0.418434"
                            fullinertia="0.00052016 0.00050569 0.00014004 1.69e-06 7.9e-06 -5.377e-05"/>
                  <joint name="LARM_JOINT4" class="arm_small" axis="0 1 0" range="-1.74533 1.74533"/>
                  <geom name="LARM_wrist" type="capsule" size="0.03725" fromto="-0.00375 0.0224 -0.07895 -0.00375 0.0224 -0.01285"/>
                  <body name="LARM_JOINT5_Link" pos="-0.047 0 -0.09" gravcomp="1">
                    <inertial pos="-0.048476 -3.2e-06 -0.0388988" mass="1.05156"
                              fullinertia="0.00194072 0.00209392 0.00035788 1.1e-07 -0.00042482 1.2e-07"/>
                    <joint name="LARM_JOINT5" class="arm_small" axis="1 0 0" range="-2.84489 2.84489"/>
                    <geom name="LARM_flange" pos="0.019 0 0" size="0.019 0.022 0.022"/>
                    <!-- Tool mount: site z = approach (-x_J5), site x = closing direction (+y_J5). -->
                    <site name="larm_mount" quat="0.5 -0.5 -0.5 0.5"/>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>

        <!-- Right arm: mirror image (y offsets, J0 roll, J3 limits, products of inertia). -->
        <body name="RARM_JOINT0_Link" pos="0 -0.145 0.370296" euler="0.261799 0 0" gravcomp="1">
          <inertial pos="-0.00226388 0.00521383 0.0156081" mass="1.32626"
                    fullinertia="0.00207537 0.00240295 0.00141912 -0.00011276 8.927e-05 4.57e-05"/>
          <joint name="RARM_JOINT0" class="arm_large" axis="0 0 1" range="-1.53589 1.53589"/>
          <geom name="RARM_shoulder" type="capsule" size="0.04335" fromto="-0.00135 -0.0074 -0.01805 -0.00135 -0.0074 0.05125"/>
          <body name="RARM_JOINT1_Link" gravcomp="1">
            <inertial pos="-5.236e-05 -0.0583134 -0.107061" mass="1.14898"
                      fullinertia="0.0154168 0.0147117 0.00126575 -9.7e-07 3.52e-06 -0.00213705"/>
            <joint name="RARM_JOINT1" class="arm_large" axis="0 1 0" range="-2.44346 1.0472"/>
            <geom name="RARM_upperarm" type="capsule" size="0.05865" fromto="-0.02235 -0.11475 -0.22635 -0.02235 -0.11475 -0.02265"/>
            <body name="RARM_JOINT2_Link" pos="0 -0.095 -0.25" gravcomp="1">
              <inertial pos="-2.254e-05 -0.00167107 -0.0715116" mass="0.577518"
                        fullinertia="0.00143966 0.00141763 0.0001972 3e-07 1.2e-06 7.596e-05"/>
              <joint name="RARM_JOINT2" class="arm_large" axis="0 1 0" range="-2.75762 0"/>
              <geom name="RARM_elbow" type="capsule" size="0.0519" fromto="-0.017 -0.0214 -0.1011 -0.017 -0.0214 -0.0172"/>
              <body name="RARM_JOINT3_Link" pos="-0.03 0 0" gravcomp="1">
                <inertial pos="-1.788e-05 0.00395812 -0.202731" mass="0.457418"
                          fullinertia="0.00069205 0.00068903 0.00013509 -3e-08 5.2e-07 1.915e-05"/>
                <joint name="RARM_JOINT3" class="arm_small" axis="0 0 1" range="-2.87979 1.8326"/>
                <geom name="RARM_forearm" type="capsule" size="0.03595" fromto="-5e-05 -0.01325 -0.22225 -5e-05 -0.01325 -0.17595"/>
                <body name="RARM_JOINT4_Link" pos="0 0 -0.235" gravcomp="1">
                  <inertial pos="0.00243131 -0.00379733 -0.0577036" mass="0.418434"
                            fullinertia="0.00052016 0.00050569 0.00014004 -1.69e-06 7.9e-06 5.377e-05"/>
                  <joint name="RARM_JOINT4" class="arm_small" axis="0 1 0" range="-1.74533 1.74533"/>
                  <geom name="RARM_wrist" type="capsule" size="0.03725" fromto="-0.00375 -0.0224 -0.07895 -0.00375 -0.0224 -0.01285"/>
                  <body name="RARM_JOINT5_Link" pos="-0.047 0 -0.09" gravcomp="1">
                    <inertial pos="-0.048476 3.2e-06 -0.0388988" mass="1.05156"
                              fullinertia="0.00194072 0.00209392 0.00035788 -1.1e-07 -0.00042482 -1.2e-07"/>
                    <joint name="RARM_JOINT5" class="arm_small" axis="1 0 0" range="-2.84489 2.84489"/>
                    <geom name="RARM_flange" pos="0.019 0 0" size="0.019 0.022 0.022"/>
                    <site name="rarm_mount" quat="0.5 -0.5 -0.5 0.5"/>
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
    <position name="CHEST_JOINT0" joint="CHEST_JOINT0" class="torso" ctrlrange="-2.84489 2.84489"/>
    <position name="HEAD_JOINT0" joint="HEAD_JOINT0" class="head" ctrlrange="-1.22173 1.22173"/>
    <position name="HEAD_JOINT1" joint="HEAD_JOINT1" class="head" ctrlrange="-0.34907 1.22173"/>
    <position name="LARM_JOINT0" joint="LARM_JOINT0" class="arm_large" ctrlrange="-1.53589 1.53589"/>
    <position name="LARM_JOINT1" joint="LARM_JOINT1" class="arm_large" ctrlrange="-2.44346 1.0472"/>
    <position name="LARM_JOINT2" joint="LARM_JOINT2" class="arm_large" ctrlrange="-2.75762 0"/>
    <position name="LARM_JOINT3" joint="LARM_JOINT3" class="arm_small" ctrlrange="-1.8326 2.87979"/>
    <position name="LARM_JOINT4" joint="LARM_JOINT4" class="arm_small" ctrlrange="-1.74533 1.74533"/>
    <position name="LARM_JOINT5" joint="LARM_JOINT5" class="arm_small" ctrlrange="-2.84489 2.84489"/>
    <position name="RARM_JOINT0" joint="RARM_JOINT0" class="arm_large" ctrlrange="-1.53589 1.53589"/>
    <position name="RARM_JOINT1" joint="RARM_JOINT1" class="arm_large" ctrlrange="-2.44346 1.0472"/>
    <position name="RARM_JOINT2" joint="RARM_JOINT2" class="arm_large" ctrlrange="-2.75762 0"/>
    <position name="RARM_JOINT3" joint="RARM_JOINT3" class="arm_small" ctrlrange="-2.87979 1.8326"/>
    <position name="RARM_JOINT4" joint="RARM_JOINT4" class="arm_small" ctrlrange="-1.74533 1.74533"/>
    <position name="RARM_JOINT5" joint="RARM_JOINT5" class="arm_small" ctrlrange="-2.84489 2.84489"/>
  </actuator>

  <!--
    Named poses in tree order CHEST, HEAD0, HEAD1, LARM0-5, RARM0-5 (qpos and actuator order
    both; note hrpsys's flat vectors put RARM before LARM).
    init = hironx_client _InitialPose, factory = _InitialPose_Factory, off = NextageClient.OffPose.
  -->
  <keyframe>
    <key name="init"
         qpos="0 0 0  0.010472 0 -1.745329 -0.265290 0.164061 -0.055851  -0.010472 0 -1.745329 0.265290 0.164061 0.055851"
         ctrl="0 0 0  0.010472 0 -1.745329 -0.265290 0.164061 -0.055851  -0.010472 0 -1.745329 0.265290 0.164061 0.055851"/>
    <key name="factory"
         qpos="0 0 0  0 0 -2.268928 0 0 0  0 0 -2.268928 0 0 0"
         ctrl="0 0 0  0 0 -2.268928 0 0 0  0 0 -2.268928 0 0 0"/>
    <key name="off"
         qpos="0 0 0  -0.436332 -2.44346 -2.617994 -0.785398 0 0  0.436332 -2.44346 -2.617994 0.785398 0 0"
         ctrl="0 0 0  -0.436332 -2.44346 -2.617994 -0.785398 0 0  0.436332 -2.44346 -2.617994 0.785398 0 0"/>
  </keyframe>
</mujoco>
