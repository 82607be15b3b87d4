<!--
  The Harada-lab NEXTAGE bin-picking cell (docs/cell.md §5.1), world frame: floor at z = 0, robot
  WAIST at (0, 0, 0.97), x forward, y to the robot's left.
  The numbers are config/cell.toml's: the twin rewrites every position and size of the table,
  bin, trays, staging sites and top-down camera from the layout file it is given
  (twin/sim/cell_mjcf.py), so edit config/cell.toml (or your own copy), not this file.
  Table top at z = 0.911 (WAIST -0.059, as in pyproj_cable.cnoid); main bin centred at
  (0.53, 0.06) on it, inner floor at z = 0.919; two drop trays, one beside the bin on each side,
  within reach of the arm on that side; a PhoXi-M-like depth camera 1.0 m above the bin floor.
-->
<mujoco model="cell">
  <compiler angle="radian" autolimits="true"/>

  <!-- Recommended settings for piles of hooking parts (docs/twin-physics.md §1-2). -->
  <option timestep="0.002" integrator="implicitfast" cone="elliptic" impratio="10">
    <flag speculative="enable"/>
  </option>

  <!-- Pinned extent, so the clip planes (fractions of it) do not move when models are added. -->
  <statistic center="0.4 0 1.0" extent="2"/>
  <visual>
    <map znear="0.01" zfar="3"/>
    <global offwidth="2064" offheight="1544" azimuth="200" elevation="-25"/>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3" specular="0 0 0"/>
    <quality shadowsize="2048"/>
  </visual>

  <default>
    <default class="cell">
      <geom type="box" contype="1" conaffinity="3" condim="3" solref="0.005 1" friction="0.6 0.005 0.0001"/>
      <default class="table">
        <geom rgba="0.75 0.65 0.5 1"/>
      </default>
      <default class="bin">
        <geom rgba="0.2 0.45 0.75 1"/>
      </default>
      <default class="tray">
        <geom rgba="0.3 0.7 0.35 1"/>
      </default>
    </default>
  </default>

  <asset>
    <texture type="skybox" builtin="gradient" rgb1="0.3 0.5 0.7" rgb2="0 0 0" width="512" height="3072"/>
    <texture type="2d" name="groundplane" builtin="checker" mark="edge" rgb1="0.2 0.3 0.4"
             rgb2="0.1 0.2 0.3" markrgb="0.8 0.8 0.8" width="300" height="300"/>
    <material name="groundplane" texture="groundplane" texuniform="true" texrepeat="5 5" reflectance="0.1"/>
  </asset>

  <worldbody>
    <light pos="0.5 0 3" dir="0 0 -1" directional="true"/>
    <geom name="floor" size="0 0 0.05" type="plane" material="groundplane" contype="1" conaffinity="3"/>

    <body name="table" childclass="cell">
      <!-- top 0.60 x 1.10 m, 25 mm thick, surface at z = 0.911 -->
      <geom name="table_top" class="table" pos="0.54 0 0.8985" size="0.3 0.55 0.0125"/>
      <geom name="table_leg0" class="table" pos="0.3425 0.3575 0.443" size="0.0225 0.0225 0.443"/>
      <geom name="table_leg1" class="table" pos="0.7375 0.3575 0.443" size="0.0225 0.0225 0.443"/>
      <geom name="table_leg2" class="table" pos="0.3425 -0.3575 0.443" size="0.0225 0.0225 0.443"/>
      <geom name="table_leg3" class="table" pos="0.7375 -0.3575 0.443" size="0.0225 0.0225 0.443"/>
    </body>

    <!-- Main bin: outer 0.435 x 0.518 x 0.128 m, walls 20 mm, floor 8 mm (container.wrl). -->
    <body name="bin" pos="0.53 0.06 0.911" childclass="cell">
      <geom name="bin_floor" class="bin" pos="0 0 0.004" size="0.2175 0.259 0.004"/>
      <geom name="bin_wall_front" class="bin" pos="0.2075 0 0.064" size="0.01 0.259 0.064"/>
      <geom name="bin_wall_back" class="bin" pos="-0.2075 0 0.064" size="0.01 0.259 0.064"/>
      <geom name="bin_wall_left" class="bin" pos="0 0.249 0.064" size="0.1975 0.01 0.064"/>
      <geom name="bin_wall_right" class="bin" pos="0 -0.249 0.064" size="0.1975 0.01 0.064"/>
      <site name="bin_floor_center" pos="0 0 0.008" size="0.005" group="4"/>
    </body>

    <!-- Output trays, one per arm on the table strip between the robot and the bin's side,
         under that arm's observe pose: outer 0.14 x 0.17 x 0.05 m, 5 mm walls, 8 mm floor.
         Beyond each tray (further from the robot) lies the free table area where verified
         picks lay parts down for the camera to count (the staging spot, twin/cell/poses.py). -->
    <body name="tray_left" pos="0.31 0.42 0.911" childclass="cell">
      <geom name="tray_left_floor" class="tray" pos="0 0 0.004" size="0.07 0.085 0.004"/>
      <geom name="tray_left_wall0" class="tray" pos="0.0675 0 0.025" size="0.0025 0.085 0.025"/>
      <geom name="tray_left_wall1" class="tray" pos="-0.0675 0 0.025" size="0.0025 0.085 0.025"/>
      <geom name="tray_left_wall2" class="tray" pos="0 0.0825 0.025" size="0.065 0.0025 0.025"/>
      <geom name="tray_left_wall3" class="tray" pos="0 -0.0825 0.025" size="0.065 0.0025 0.025"/>
      <site name="tray_left_center" pos="0 0 0.008" size="0.005" group="4"/>
    </body>
    <body name="tray_right" pos="0.31 -0.36 0.911" childclass="cell">
      <geom name="tray_right_floor" class="tray" pos="0 0 0.004" size="0.07 0.085 0.004"/>
      <geom name="tray_right_wall0" class="tray" pos="0.0675 0 0.025" size="0.0025 0.085 0.025"/>
      <geom name="tray_right_wall1" class="tray" pos="-0.0675 0 0.025" size="0.0025 0.085 0.025"/>
      <geom name="tray_right_wall2" class="tray" pos="0 0.0825 0.025" size="0.065 0.0025 0.025"/>
      <geom name="tray_right_wall3" class="tray" pos="0 -0.0825 0.025" size="0.065 0.0025 0.025"/>
      <site name="tray_right_center" pos="0 0 0.008" size="0.005" group="4"/>
    </body>

    <!-- Staging spots: the areas the camera check watches on the free table beyond each tray
         (flat boxes on the table top, group 4: drawn only when asked for). -->
    <site name="staging_left" type="box" pos="0.51 0.385 0.9115" size="0.11 0.055 0.0005"
          group="4" rgba="1 0.8 0 0.3"/>
    <site name="staging_right" type="box" pos="0.51 -0.325 0.9115" size="0.11 0.055 0.0005"
          group="4" rgba="1 0.8 0 0.3"/>

    <!--
      PhoXi 3D Scanner M-like camera, 1.0 m above the bin floor, looking straight down.
      fovy 37.6 deg (from fy = 2268.9 px at 1544 rows). Image u (right) = world +y, image v (down)
      = world +x, as in the lab's calibration.
    -->
    <camera name="topdown" pos="0.53 0.06 1.919" xyaxes="0 1 0 -1 0 0" fovy="37.6"/>
    <camera name="overview" pos="1.6 0.9 1.7" xyaxes="-0.5 0.866 0 -0.35 -0.2 0.915" fovy="45"/>
  </worldbody>
</mujoco>
