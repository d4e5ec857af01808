<mujoco model="rrins">
  <!--
    Redundant rotating INS: a tetrahedral IMU (4 gyros + 4 accelerometers) on a three-axis
    gimbal. Frames, joints, sites, actuators and the chosen masses are described in README.md.

    Kinematics: world (= local ENU: x east, y north, z up) -> base (fixed) -> outer gimbal
    (hinge "outer" about world z, angle = -heading) -> middle gimbal (hinge "middle" about
    body x, angle = pitch) -> inner gimbal (hinge "inner" about body y, angle = roll) -> IMU
    block (rigid). Every body frame is parallel to its parent at zero joint angles, so the IMU
    body orientation is exactly C_bn = Rz(q_outer) Rx(q_middle) Ry(q_inner).

    Sensor sites: site imu_site_i has z axis h_i (paper eq. 13); read component 2 of the
    3-axis gyro_i / accel_i for the single-axis reading. rrins_mj.platform.build_model
    replaces these four sites and their sensors for any other layout.
  -->
  <compiler angle="radian" autolimits="true"/>

  <option timestep="0.001" integrator="implicitfast" gravity="0 0 -9.8"/>

  <default>
    <default class="rrins">
      <geom contype="0" conaffinity="0" group="2" density="0"/>
      <site group="3"/>
      <!-- bearings + slip rings: viscous 0.2 N m s/rad, Coulomb 0.01 N m (MuJoCo's soft
           friction: the servo creeps through it to 10 nrad in ~4 s, see README), rotor
           inertia 0.01 kg m^2 -->
      <joint type="hinge" damping="0.2" armature="0.01" frictionloss="0.01"/>
      <default class="gimbal_frame">
        <geom type="box" material="anodised"/>
      </default>
      <default class="bearing">
        <geom type="cylinder" material="steel"/>
      </default>
      <default class="imu_case">
        <geom type="box" material="imu_black"/>
      </default>
      <default class="sensor_site">
        <site type="cylinder" size="0.014 0.004" material="sensor_gold" group="2"/>
      </default>
      <!-- pid servos with pos + vel setpoints (the platform feeds a smooth min-jerk
           trajectory). Gravity is compensated by gravcomp on every gimbal body (the gimbal is
           balanced), so no integral action is needed: ki="0" (see README.md, "Servos") -->
      <default class="servo">
        <pid input="pos vel" forcelimited="true"/>
      </default>
    </default>
  </default>

  <asset>
    <material name="anodised" rgba="0.15 0.32 0.62 1" specular="0.4" shininess="0.6"/>
    <material name="anodised_light" rgba="0.55 0.62 0.70 1" specular="0.4" shininess="0.6"/>
    <material name="steel" rgba="0.72 0.72 0.74 1" specular="0.8" shininess="0.9"
      reflectance="0.1"/>
    <material name="base_grey" rgba="0.25 0.25 0.27 1" specular="0.2"/>
    <material name="imu_black" rgba="0.08 0.08 0.09 1" specular="0.5" shininess="0.5"/>
    <material name="sensor_gold" rgba="0.85 0.65 0.15 1" specular="0.8" shininess="0.8"/>
    <material name="accent_red" rgba="0.75 0.12 0.10 1"/>
  </asset>

  <worldbody>
    <body name="base" childclass="rrins">
      <!-- pedestal and turntable bearing; fixed to the world (the local ENU frame) -->
      <geom name="base_plate" type="box" size="0.30 0.30 0.02" pos="0 0 0.02"
        material="base_grey"/>
      <geom name="pedestal" type="cylinder" size="0.07 0.10" pos="0 0 0.14"
        material="base_grey"/>
      <geom name="outer_bearing" class="bearing" size="0.10 0.02" pos="0 0 0.26"/>
      <body name="outer_gimbal" pos="0 0 0.65" gravcomp="1">
        <!-- U-shaped yoke turning about the vertical; its arms carry the middle axis (x) -->
        <inertial pos="0 0 -0.17" mass="6.0" diaginertia="0.36 0.12 0.40"/>
        <joint name="outer" axis="0 0 1"/>
        <geom name="outer_hub" class="bearing" size="0.08 0.03" pos="0 0 -0.34"/>
        <geom name="outer_crossbar" class="gimbal_frame" size="0.34 0.04 0.02"
          pos="0 0 -0.32"/>
        <geom name="outer_arm_pos" class="gimbal_frame" size="0.02 0.04 0.17"
          pos="0.32 0 -0.17"/>
        <geom name="outer_arm_neg" class="gimbal_frame" size="0.02 0.04 0.17"
          pos="-0.32 0 -0.17"/>
        <geom name="outer_pivot_pos" class="bearing" size="0.035 0.02" pos="0.32 0 0"
          zaxis="1 0 0"/>
        <geom name="outer_pivot_neg" class="bearing" size="0.035 0.02" pos="-0.32 0 0"
          zaxis="1 0 0"/>
        <body name="middle_gimbal" gravcomp="1">
          <!-- square ring, horizontal at zero pose, turning about x (pitch) -->
          <inertial pos="0 0 0" mass="4.0" diaginertia="0.17 0.17 0.33"/>
          <joint name="middle" axis="1 0 0" range="-1.4835298641951802 1.4835298641951802"/>
          <geom name="middle_bar_xpos" class="gimbal_frame" size="0.015 0.25 0.02"
            pos="0.25 0 0" material="anodised_light"/>
          <geom name="middle_bar_xneg" class="gimbal_frame" size="0.015 0.25 0.02"
            pos="-0.25 0 0" material="anodised_light"/>
          <geom name="middle_bar_ypos" class="gimbal_frame" size="0.235 0.015 0.02"
            pos="0 0.25 0" material="anodised_light"/>
          <geom name="middle_bar_yneg" class="gimbal_frame" size="0.235 0.015 0.02"
            pos="0 -0.25 0" material="anodised_light"/>
          <geom name="middle_shaft_pos" class="bearing" size="0.015 0.025" pos="0.29 0 0"
            zaxis="1 0 0"/>
          <geom name="middle_shaft_neg" class="bearing" size="0.015 0.025" pos="-0.29 0 0"
            zaxis="1 0 0"/>
          <geom name="middle_pivot_pos" class="bearing" size="0.03 0.02" pos="0 0.25 0"
            zaxis="0 1 0"/>
          <geom name="middle_pivot_neg" class="bearing" size="0.03 0.02" pos="0 -0.25 0"
            zaxis="0 1 0"/>
          <body name="inner_gimbal" gravcomp="1">
            <!-- square ring, vertical in the y-z plane at zero pose, turning about y (roll) -->
            <inertial pos="0.001 0 0" mass="2.5" diaginertia="0.13 0.07 0.07"/>
            <joint name="inner" axis="0 1 0"/>
            <geom name="inner_bar_ypos" class="gimbal_frame" size="0.015 0.015 0.20"
              pos="0 0.20 0"/>
            <geom name="inner_bar_yneg" class="gimbal_frame" size="0.015 0.015 0.20"
              pos="0 -0.20 0"/>
            <geom name="inner_bar_zpos" class="gimbal_frame" size="0.015 0.185 0.015"
              pos="0 0 0.185"/>
            <geom name="inner_bar_zneg" class="gimbal_frame" size="0.015 0.185 0.015"
              pos="0 0 -0.185"/>
            <geom name="inner_shaft_pos" class="bearing" size="0.012 0.02" pos="0 0.235 0"
              zaxis="0 1 0"/>
            <geom name="inner_shaft_neg" class="bearing" size="0.012 0.02" pos="0 -0.235 0"
              zaxis="0 1 0"/>
            <geom name="imu_mount_top" class="bearing" size="0.02 0.045" pos="0 0 0.125"/>
            <geom name="imu_mount_bottom" class="bearing" size="0.02 0.045" pos="0 0 -0.125"/>
            <body name="imu" gravcomp="1">
              <!-- the IMU body frame b (x right, y forward, z up): rigid on the inner gimbal -->
              <inertial pos="0.002 -0.001 0.003" mass="4.0" diaginertia="0.0171 0.0171 0.0171"/>
              <geom name="imu_case" class="imu_case" size="0.08 0.08 0.08"/>
              <geom name="imu_forward_mark" type="box" size="0.01 0.004 0.03"
                pos="0 0.082 0" material="accent_red"/>
              <site name="imu_origin" type="sphere" size="0.005"/>
              <!-- tetrahedral axes h1..h4 (paper eq. 13), sensors 5 cm off the centre -->
              <site name="imu_site_0" class="sensor_site" pos="0 0 -0.05" zaxis="0 0 -1"/>
              <site name="imu_site_1" class="sensor_site"
                pos="0.04714045207910317 0 0.016666666666666666"
                zaxis="0.9428090415820634 0 0.3333333333333333"/>
              <site name="imu_site_2" class="sensor_site"
                pos="-0.023570226039551584 0.04082482904638630 0.016666666666666666"
                zaxis="-0.4714045207910317 0.8164965809277261 0.3333333333333333"/>
              <site name="imu_site_3" class="sensor_site"
                pos="-0.023570226039551584 -0.04082482904638630 0.016666666666666666"
                zaxis="-0.4714045207910317 -0.8164965809277261 0.3333333333333333"/>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <!-- direct-drive brushless torque motors with encoder feedback; forcerange = peak torque -->
    <pid name="servo_outer" class="servo" joint="outer" kp="2200" kv="90" ki="0"
      forcerange="-20 20"/>
    <pid name="servo_middle" class="servo" joint="middle" kp="900" kv="36" ki="0"
      forcerange="-12 12"/>
    <pid name="servo_inner" class="servo" joint="inner" kp="280" kv="11" ki="0"
      forcerange="-6 6"/>
  </actuator>

  <sensor>
    <gyro name="gyro_0" site="imu_site_0"/>
    <gyro name="gyro_1" site="imu_site_1"/>
    <gyro name="gyro_2" site="imu_site_2"/>
    <gyro name="gyro_3" site="imu_site_3"/>
    <accelerometer name="accel_0" site="imu_site_0"/>
    <accelerometer name="accel_1" site="imu_site_1"/>
    <accelerometer name="accel_2" site="imu_site_2"/>
    <accelerometer name="accel_3" site="imu_site_3"/>
    <jointpos name="encoder_outer" joint="outer"/>
    <jointpos name="encoder_middle" joint="middle"/>
    <jointpos name="encoder_inner" joint="inner"/>
  </sensor>
</mujoco>
