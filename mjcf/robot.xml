<!--
  shellflip robot: the paper's 5 kg, 0.95 m tall, 1 m long shell-backed quadruped
  (Actuators 2023, 12, 110, Figs. 2-4). MuJoCo 2.2.2 (Debian) loads it.

  Body frame of "shell": origin at the arc centre O', x along the body's length,
  +z through the top of the dome (up when standing). The shell's cross-section is a
  circular segment: arc radius R = 0.55 m, closed by the belly chord at h = 0.10 m
  from O' (segment height 0.45 m, chord 1.08 m, edge angle acos(h/R) = 79.5 deg).
  Inverted, the robot rests on the arc and rolls about x. See docs/model.md.
-->
<mujoco model="shellflip">
  <compiler angle="radian" inertiafromgeom="auto"/>
  <option timestep="0.002"/>

  <asset>
    <!-- two arcs of 121 points at x = -0.5 and x = +0.5; the convex hull is the shell -->
    <mesh name="shell" vertex="-0.5000 -0.54083 0.10000  -0.5000 -0.53837 0.11248  -0.5000 -0.53563 0.12491  -0.5000 -0.53260 0.13726  -0.5000 -0.52928 0.14954  -0.5000 -0.52568 0.16175  -0.5000 -0.52180 0.17386  -0.5000 -0.51764 0.18589  -0.5000 -0.51320 0.19781  -0.5000 -0.50848 0.20963  -0.5000 -0.50350 0.22133  -0.5000 -0.49825 0.23292  -0.5000 -0.49272 0.24438  -0.5000 -0.48694 0.25571  -0.5000 -0.48089 0.26691  -0.5000 -0.47459 0.27796  -0.5000 -0.46804 0.28886  -0.5000 -0.46123 0.29961  -0.5000 -0.45418 0.31020  -0.5000 -0.44688 0.32062  -0.5000 -0.43934 0.33087  -0.5000 -0.43157 0.34095  -0.5000 -0.42357 0.35084  -0.5000 -0.41534 0.36054  -0.5000 -0.40689 0.37005  -0.5000 -0.39822 0.37937  -0.5000 -0.38934 0.38848  -0.5000 -0.38025 0.39738  -0.5000 -0.37096 0.40607  -0.5000 -0.36147 0.41454  -0.5000 -0.35178 0.42279  -0.5000 -0.34191 0.43081  -0.5000 -0.33185 0.43861  -0.5000 -0.32162 0.44616  -0.5000 -0.31121 0.45348  -0.5000 -0.30064 0.46056  -0.5000 -0.28991 0.46739  -0.5000 -0.27902 0.47397  -0.5000 -0.26798 0.48030  -0.5000 -0.25680 0.48637  -0.5000 -0.24548 0.49218  -0.5000 -0.23403 0.49773  -0.5000 -0.22245 0.50301  -0.5000 -0.21076 0.50802  -0.5000 -0.19895 0.51276  -0.5000 -0.18704 0.51722  -0.5000 -0.17502 0.52141  -0.5000 -0.16292 0.52532  -0.5000 -0.15072 0.52894  -0.5000 -0.13845 0.53229  -0.5000 -0.12610 0.53535  -0.5000 -0.11368 0.53812  -0.5000 -0.10120 0.54061  -0.5000 -0.08867 0.54280  -0.5000 -0.07609 0.54471  -0.5000 -0.06347 0.54633  -0.5000 -0.05082 0.54765  -0.5000 -0.03814 0.54868  -0.5000 -0.02544 0.54941  -0.5000 -0.01272 0.54985  -0.5000 0.00000 0.55000  -0.5000 0.01272 0.54985  -0.5000 0.02544 0.54941  -0.5000 0.03814 0.54868  -0.5000 0.05082 0.54765  -0.5000 0.06347 0.54633  -0.5000 0.07609 0.54471  -0.5000 0.08867 0.54280  -0.5000 0.10120 0.54061  -0.5000 0.11368 0.53812  -0.5000 0.12610 0.53535  -0.5000 0.13845 0.53229  -0.5000 0.15072 0.52894  -0.5000 0.16292 0.52532  -0.5000 0.17502 0.52141  -0.5000 0.18704 0.51722  -0.5000 0.19895 0.51276  -0.5000 0.21076 0.50802  -0.5000 0.22245 0.50301  -0.5000 0.23403 0.49773  -0.5000 0.24548 0.49218  -0.5000 0.25680 0.48637  -0.5000 0.26798 0.48030  -0.5000 0.27902 0.47397  -0.5000 0.28991 0.46739  -0.5000 0.30064 0.46056  -0.5000 0.31121 0.45348  -0.5000 0.32162 0.44616  -0.5000 0.33185 0.43861  -0.5000 0.34191 0.43081  -0.5000 0.35178 0.42279  -0.5000 0.36147 0.41454  -0.5000 0.37096 0.40607  -0.5000 0.38025 0.39738  -0.5000 0.38934 0.38848  -0.5000 0.39822 0.37937  -0.5000 0.40689 0.37005  -0.5000 0.41534 0.36054  -0.5000 0.42357 0.35084  -0.5000 0.43157 0.34095  -0.5000 0.43934 0.33087  -0.5000 0.44688 0.32062  -0.5000 0.45418 0.31020  -0.5000 0.46123 0.29961  -0.5000 0.46804 0.28886  -0.5000 0.47459 0.27796  -0.5000 0.48089 0.26691  -0.5000 0.48694 0.25571  -0.5000 0.49272 0.24438  -0.5000 0.49825 0.23292  -0.5000 0.50350 0.22133  -0.5000 0.50848 0.20963  -0.5000 0.51320 0.19781  -0.5000 0.51764 0.18589  -0.5000 0.52180 0.17386  -0.5000 0.52568 0.16175  -0.5000 0.52928 0.14954  -0.5000 0.53260 0.13726  -0.5000 0.53563 0.12491  -0.5000 0.53837 0.11248  -0.5000 0.54083 0.10000  0.5000 -0.54083 0.10000  0.5000 -0.53837 0.11248  0.5000 -0.53563 0.12491  0.5000 -0.53260 0.13726  0.5000 -0.52928 0.14954  0.5000 -0.52568 0.16175  0.5000 -0.52180 0.17386  0.5000 -0.51764 0.18589  0.5000 -0.51320 0.19781  0.5000 -0.50848 0.20963  0.5000 -0.50350 0.22133  0.5000 -0.49825 0.23292  0.5000 -0.49272 0.24438  0.5000 -0.48694 0.25571  0.5000 -0.48089 0.26691  0.5000 -0.47459 0.27796  0.5000 -0.46804 0.28886  0.5000 -0.46123 0.29961  0.5000 -0.45418 0.31020  0.5000 -0.44688 0.32062  0.5000 -0.43934 0.33087  0.5000 -0.43157 0.34095  0.5000 -0.42357 0.35084  0.5000 -0.41534 0.36054  0.5000 -0.40689 0.37005  0.5000 -0.39822 0.37937  0.5000 -0.38934 0.38848  0.5000 -0.38025 0.39738  0.5000 -0.37096 0.40607  0.5000 -0.36147 0.41454  0.5000 -0.35178 0.42279  0.5000 -0.34191 0.43081  0.5000 -0.33185 0.43861  0.5000 -0.32162 0.44616  0.5000 -0.31121 0.45348  0.5000 -0.30064 0.46056  0.5000 -0.28991 0.46739  0.5000 -0.27902 0.47397  0.5000 -0.26798 0.48030  0.5000 -0.25680 0.48637  0.5000 -0.24548 0.49218  0.5000 -0.23403 0.49773  0.5000 -0.22245 0.50301  0.5000 -0.21076 0.50802  0.5000 -0.19895 0.51276  0.5000 -0.18704 0.51722  0.5000 -0.17502 0.52141  0.5000 -0.16292 0.52532  0.5000 -0.15072 0.52894  0.5000 -0.13845 0.53229  0.5000 -0.12610 0.53535  0.5000 -0.11368 0.53812  0.5000 -0.10120 0.54061  0.5000 -0.08867 0.54280  0.5000 -0.07609 0.54471  0.5000 -0.06347 0.54633  0.5000 -0.05082 0.54765  0.5000 -0.03814 0.54868  0.5000 -0.02544 0.54941  0.5000 -0.01272 0.54985  0.5000 0.00000 0.55000  0.5000 0.01272 0.54985  0.5000 0.02544 0.54941  0.5000 0.03814 0.54868  0.5000 0.05082 0.54765  0.5000 0.06347 0.54633  0.5000 0.07609 0.54471  0.5000 0.08867 0.54280  0.5000 0.10120 0.54061  0.5000 0.11368 0.53812  0.5000 0.12610 0.53535  0.5000 0.13845 0.53229  0.5000 0.15072 0.52894  0.5000 0.16292 0.52532  0.5000 0.17502 0.52141  0.5000 0.18704 0.51722  0.5000 0.19895 0.51276  0.5000 0.21076 0.50802  0.5000 0.22245 0.50301  0.5000 0.23403 0.49773  0.5000 0.24548 0.49218  0.5000 0.25680 0.48637  0.5000 0.26798 0.48030  0.5000 0.27902 0.47397  0.5000 0.28991 0.46739  0.5000 0.30064 0.46056  0.5000 0.31121 0.45348  0.5000 0.32162 0.44616  0.5000 0.33185 0.43861  0.5000 0.34191 0.43081  0.5000 0.35178 0.42279  0.5000 0.36147 0.41454  0.5000 0.37096 0.40607  0.5000 0.38025 0.39738  0.5000 0.38934 0.38848  0.5000 0.39822 0.37937  0.5000 0.40689 0.37005  0.5000 0.41534 0.36054  0.5000 0.42357 0.35084  0.5000 0.43157 0.34095  0.5000 0.43934 0.33087  0.5000 0.44688 0.32062  0.5000 0.45418 0.31020  0.5000 0.46123 0.29961  0.5000 0.46804 0.28886  0.5000 0.47459 0.27796  0.5000 0.48089 0.26691  0.5000 0.48694 0.25571  0.5000 0.49272 0.24438  0.5000 0.49825 0.23292  0.5000 0.50350 0.22133  0.5000 0.50848 0.20963  0.5000 0.51320 0.19781  0.5000 0.51764 0.18589  0.5000 0.52180 0.17386  0.5000 0.52568 0.16175  0.5000 0.52928 0.14954  0.5000 0.53260 0.13726  0.5000 0.53563 0.12491  0.5000 0.53837 0.11248  0.5000 0.54083 0.10000"/>
  </asset>

  <default>
    <geom contype="0" conaffinity="1" condim="3" friction="1 0.005 0.0001"/>
    <default class="limb">
      <geom type="capsule" size="0.02" rgba="0.25 0.25 0.3 1"/>
    </default>
    <default class="foot">
      <!-- rubber: density 1.3 g/cm^3 (0.030 kg), high friction -->
      <geom type="sphere" size="0.0177" density="1300" friction="1.2 0.005 0.0001" rgba="0.1 0.1 0.1 1"/>
    </default>
    <default class="hip">
      <!-- swings the leg sideways about the long axis; damping acts as the motor's speed limit -->
      <joint type="hinge" axis="1 0 0" range="-1.6 1.6" limited="true" damping="3" armature="0.01"/>
    </default>
    <default class="knee">
      <joint type="hinge" axis="1 0 0" range="-0.2 2.6" limited="true" damping="1" armature="0.01"/>
    </default>
    <default class="hip_servo">
      <!-- position servo: ctrl is the hip target in rad; torque capped at 40 N x 0.45 m = 18 N m -->
      <general ctrllimited="true" ctrlrange="-1.45 1.45" forcelimited="true" forcerange="-18 18"
               gaintype="fixed" biastype="affine" gainprm="60" biasprm="0 -60 -1"/>
    </default>
    <default class="knee_servo">
      <!-- stiff servo that holds the knee (straight at ctrl = 0) -->
      <general ctrllimited="true" ctrlrange="-0.2 2.6" forcelimited="true" forcerange="-30 30"
               gaintype="fixed" biastype="affine" gainprm="300" biasprm="0 -300 -3"/>
    </default>
  </default>

  <worldbody>
    <light name="sun" pos="0 0 4" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="20 20 0.1" contype="1" conaffinity="1" rgba="0.8 0.85 0.8 1"/>
    <body name="shell" pos="0 0 0.55" quat="0 1 0 0">
      <freejoint name="root"/>
      <!-- thin closed shell (arc, belly plate, end caps) of uniform areal density -->
      <inertial pos="0 0 0.2733" mass="3.8" diaginertia="0.5130 0.5626 0.8643"/>
      <geom name="shell" type="mesh" mesh="shell" rgba="0.85 0.45 0.2 1"/>
      <site name="imu" pos="0 0 0" size="0.02"/>
      <body name="thigh_fl" pos="0.4 0.50 0.07">
        <joint name="hip_fl" class="hip"/>
        <geom name="thigh_fl" class="limb" fromto="0 0 0 0 0 -0.225" mass="0.18"/>
        <body name="shin_fl" pos="0 0 -0.225">
          <joint name="knee_fl" class="knee"/>
          <geom name="shin_fl" class="limb" fromto="0 0 0 0 0 -0.225" size="0.016" mass="0.09"/>
          <geom name="foot_fl" class="foot" pos="0 0 -0.225"/>
          <site name="foot_fl" pos="0 0 -0.225" size="0.022"/>
        </body>
      </body>
      <body name="thigh_fr" pos="0.4 -0.50 0.07">
        <joint name="hip_fr" class="hip"/>
        <geom name="thigh_fr" class="limb" fromto="0 0 0 0 0 -0.225" mass="0.18"/>
        <body name="shin_fr" pos="0 0 -0.225">
          <joint name="knee_fr" class="knee"/>
          <geom name="shin_fr" class="limb" fromto="0 0 0 0 0 -0.225" size="0.016" mass="0.09"/>
          <geom name="foot_fr" class="foot" pos="0 0 -0.225"/>
          <site name="foot_fr" pos="0 0 -0.225" size="0.022"/>
        </body>
      </body>
      <body name="thigh_hl" pos="-0.4 0.50 0.07">
        <joint name="hip_hl" class="hip"/>
        <geom name="thigh_hl" class="limb" fromto="0 0 0 0 0 -0.225" mass="0.18"/>
        <body name="shin_hl" pos="0 0 -0.225">
          <joint name="knee_hl" class="knee"/>
          <geom name="shin_hl" class="limb" fromto="0 0 0 0 0 -0.225" size="0.016" mass="0.09"/>
          <geom name="foot_hl" class="foot" pos="0 0 -0.225"/>
          <site name="foot_hl" pos="0 0 -0.225" size="0.022"/>
        </body>
      </body>
      <body name="thigh_hr" pos="-0.4 -0.50 0.07">
        <joint name="hip_hr" class="hip"/>
        <geom name="thigh_hr" class="limb" fromto="0 0 0 0 0 -0.225" mass="0.18"/>
        <body name="shin_hr" pos="0 0 -0.225">
          <joint name="knee_hr" class="knee"/>
          <geom name="shin_hr" class="limb" fromto="0 0 0 0 0 -0.225" size="0.016" mass="0.09"/>
          <geom name="foot_hr" class="foot" pos="0 0 -0.225"/>
          <site name="foot_hr" pos="0 0 -0.225" size="0.022"/>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <general name="hip_fl" class="hip_servo" joint="hip_fl"/>
    <general name="hip_fr" class="hip_servo" joint="hip_fr"/>
    <general name="hip_hl" class="hip_servo" joint="hip_hl"/>
    <general name="hip_hr" class="hip_servo" joint="hip_hr"/>
    <general name="knee_fl" class="knee_servo" joint="knee_fl"/>
    <general name="knee_fr" class="knee_servo" joint="knee_fr"/>
    <general name="knee_hl" class="knee_servo" joint="knee_hl"/>
    <general name="knee_hr" class="knee_servo" joint="knee_hr"/>
  </actuator>

  <sensor>
    <framequat name="body_quat" objtype="site" objname="imu"/>
    <gyro name="body_gyro" site="imu"/>
    <accelerometer name="body_acc" site="imu"/>
    <jointpos name="hip_fl_pos" joint="hip_fl"/>
    <jointvel name="hip_fl_vel" joint="hip_fl"/>
    <jointpos name="knee_fl_pos" joint="knee_fl"/>
    <jointvel name="knee_fl_vel" joint="knee_fl"/>
    <jointpos name="hip_fr_pos" joint="hip_fr"/>
    <jointvel name="hip_fr_vel" joint="hip_fr"/>
    <jointpos name="knee_fr_pos" joint="knee_fr"/>
    <jointvel name="knee_fr_vel" joint="knee_fr"/>
    <jointpos name="hip_hl_pos" joint="hip_hl"/>
    <jointvel name="hip_hl_vel" joint="hip_hl"/>
    <jointpos name="knee_hl_pos" joint="knee_hl"/>
    <jointvel name="knee_hl_vel" joint="knee_hl"/>
    <jointpos name="hip_hr_pos" joint="hip_hr"/>
    <jointvel name="hip_hr_vel" joint="hip_hr"/>
    <jointpos name="knee_hr_pos" joint="knee_hr"/>
    <jointvel name="knee_hr_vel" joint="knee_hr"/>
    <touch name="foot_fl_touch" site="foot_fl"/>
    <touch name="foot_fr_touch" site="foot_fr"/>
    <touch name="foot_hl_touch" site="foot_hl"/>
    <touch name="foot_hr_touch" site="foot_hr"/>
  </sensor>

  <keyframe>
    <key name="inverted" qpos="0 0 0.55 0 1 0 0 0 0 0 0 0 0 0 0"/>
    <key name="standing" qpos="0 0 0.40 1 0 0 0 0 0 0 0 0 0 0 0"/>
  </keyframe>
</mujoco>
