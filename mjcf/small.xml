<!--
  shellflip robot "small", written by scripts/make_robot.py (do not edit by hand: change the
  script's parameters and regenerate). 2.00 kg, 0.5 m long; shell arc radius
  R = 0.3 m closed by the belly chord at h = 0.08 m from the arc centre (chord 0.578 m,
  edge angle acos(h/R) = 74.5 deg); legs 0.12 + 0.12 m; hip torque cap
  3.8 N m. Frames as in mjcf/robot.xml (docs/model.md); the contract: docs/robot.md.
-->
<mujoco model="shellflip-small">
  <compiler angle="radian" inertiafromgeom="auto"/>
  <option timestep="0.002"/>

  <asset>
    <mesh name="shell" vertex="-0.2500 -0.28914 0.08000  -0.2500 -0.28733 0.08625  -0.2500 -0.28540 0.09246  -0.2500 -0.28333 0.09862  -0.2500 -0.28112 0.10474  -0.2500 -0.27878 0.11081  -0.2500 -0.27632 0.11683  -0.2500 -0.27372 0.12279  -0.2500 -0.27099 0.12870  -0.2500 -0.26814 0.13454  -0.2500 -0.26516 0.14032  -0.2500 -0.26205 0.14604  -0.2500 -0.25883 0.15169  -0.2500 -0.25548 0.15726  -0.2500 -0.25201 0.16276  -0.2500 -0.24842 0.16819  -0.2500 -0.24471 0.17354  -0.2500 -0.24090 0.17880  -0.2500 -0.23696 0.18398  -0.2500 -0.23292 0.18907  -0.2500 -0.22876 0.19408  -0.2500 -0.22450 0.19899  -0.2500 -0.22014 0.20381  -0.2500 -0.21567 0.20854  -0.2500 -0.21109 0.21316  -0.2500 -0.20642 0.21769  -0.2500 -0.20166 0.22211  -0.2500 -0.19679 0.22643  -0.2500 -0.19184 0.23065  -0.2500 -0.18679 0.23475  -0.2500 -0.18166 0.23875  -0.2500 -0.17644 0.24263  -0.2500 -0.17114 0.24640  -0.2500 -0.16576 0.25005  -0.2500 -0.16030 0.25358  -0.2500 -0.15476 0.25700  -0.2500 -0.14915 0.26029  -0.2500 -0.14348 0.26347  -0.2500 -0.13773 0.26652  -0.2500 -0.13192 0.26944  -0.2500 -0.12605 0.27224  -0.2500 -0.12012 0.27490  -0.2500 -0.11413 0.27744  -0.2500 -0.10809 0.27985  -0.2500 -0.10199 0.28213  -0.2500 -0.09585 0.28427  -0.2500 -0.08967 0.28629  -0.2500 -0.08344 0.28816  -0.2500 -0.07717 0.28990  -0.2500 -0.07087 0.29151  -0.2500 -0.06453 0.29298  -0.2500 -0.05817 0.29431  -0.2500 -0.05177 0.29550  -0.2500 -0.04536 0.29655  -0.2500 -0.03892 0.29747  -0.2500 -0.03246 0.29824  -0.2500 -0.02598 0.29887  -0.2500 -0.01950 0.29937  -0.2500 -0.01300 0.29972  -0.2500 -0.00650 0.29993  -0.2500 0.00000 0.30000  -0.2500 0.00650 0.29993  -0.2500 0.01300 0.29972  -0.2500 0.01950 0.29937  -0.2500 0.02598 0.29887  -0.2500 0.03246 0.29824  -0.2500 0.03892 0.29747  -0.2500 0.04536 0.29655  -0.2500 0.05177 0.29550  -0.2500 0.05817 0.29431  -0.2500 0.06453 0.29298  -0.2500 0.07087 0.29151  -0.2500 0.07717 0.28990  -0.2500 0.08344 0.28816  -0.2500 0.08967 0.28629  -0.2500 0.09585 0.28427  -0.2500 0.10199 0.28213  -0.2500 0.10809 0.27985  -0.2500 0.11413 0.27744  -0.2500 0.12012 0.27490  -0.2500 0.12605 0.27224  -0.2500 0.13192 0.26944  -0.2500 0.13773 0.26652  -0.2500 0.14348 0.26347  -0.2500 0.14915 0.26029  -0.2500 0.15476 0.25700  -0.2500 0.16030 0.25358  -0.2500 0.16576 0.25005  -0.2500 0.17114 0.24640  -0.2500 0.17644 0.24263  -0.2500 0.18166 0.23875  -0.2500 0.18679 0.23475  -0.2500 0.19184 0.23065  -0.2500 0.19679 0.22643  -0.2500 0.20166 0.22211  -0.2500 0.20642 0.21769  -0.2500 0.21109 0.21316  -0.2500 0.21567 0.20854  -0.2500 0.22014 0.20381  -0.2500 0.22450 0.19899  -0.2500 0.22876 0.19408  -0.2500 0.23292 0.18907  -0.2500 0.23696 0.18398  -0.2500 0.24090 0.17880  -0.2500 0.24471 0.17354  -0.2500 0.24842 0.16819  -0.2500 0.25201 0.16276  -0.2500 0.25548 0.15726  -0.2500 0.25883 0.15169  -0.2500 0.26205 0.14604  -0.2500 0.26516 0.14032  -0.2500 0.26814 0.13454  -0.2500 0.27099 0.12870  -0.2500 0.27372 0.12279  -0.2500 0.27632 0.11683  -0.2500 0.27878 0.11081  -0.2500 0.28112 0.10474  -0.2500 0.28333 0.09862  -0.2500 0.28540 0.09246  -0.2500 0.28733 0.08625  -0.2500 0.28914 0.08000  0.2500 -0.28914 0.08000  0.2500 -0.28733 0.08625  0.2500 -0.28540 0.09246  0.2500 -0.28333 0.09862  0.2500 -0.28112 0.10474  0.2500 -0.27878 0.11081  0.2500 -0.27632 0.11683  0.2500 -0.27372 0.12279  0.2500 -0.27099 0.12870  0.2500 -0.26814 0.13454  0.2500 -0.26516 0.14032  0.2500 -0.26205 0.14604  0.2500 -0.25883 0.15169  0.2500 -0.25548 0.15726  0.2500 -0.25201 0.16276  0.2500 -0.24842 0.16819  0.2500 -0.24471 0.17354  0.2500 -0.24090 0.17880  0.2500 -0.23696 0.18398  0.2500 -0.23292 0.18907  0.2500 -0.22876 0.19408  0.2500 -0.22450 0.19899  0.2500 -0.22014 0.20381  0.2500 -0.21567 0.20854  0.2500 -0.21109 0.21316  0.2500 -0.20642 0.21769  0.2500 -0.20166 0.22211  0.2500 -0.19679 0.22643  0.2500 -0.19184 0.23065  0.2500 -0.18679 0.23475  0.2500 -0.18166 0.23875  0.2500 -0.17644 0.24263  0.2500 -0.17114 0.24640  0.2500 -0.16576 0.25005  0.2500 -0.16030 0.25358  0.2500 -0.15476 0.25700  0.2500 -0.14915 0.26029  0.2500 -0.14348 0.26347  0.2500 -0.13773 0.26652  0.2500 -0.13192 0.26944  0.2500 -0.12605 0.27224  0.2500 -0.12012 0.27490  0.2500 -0.11413 0.27744  0.2500 -0.10809 0.27985  0.2500 -0.10199 0.28213  0.2500 -0.09585 0.28427  0.2500 -0.08967 0.28629  0.2500 -0.08344 0.28816  0.2500 -0.07717 0.28990  0.2500 -0.07087 0.29151  0.2500 -0.06453 0.29298  0.2500 -0.05817 0.29431  0.2500 -0.05177 0.29550  0.2500 -0.04536 0.29655  0.2500 -0.03892 0.29747  0.2500 -0.03246 0.29824  0.2500 -0.02598 0.29887  0.2500 -0.01950 0.29937  0.2500 -0.01300 0.29972  0.2500 -0.00650 0.29993  0.2500 0.00000 0.30000  0.2500 0.00650 0.29993  0.2500 0.01300 0.29972  0.2500 0.01950 0.29937  0.2500 0.02598 0.29887  0.2500 0.03246 0.29824  0.2500 0.03892 0.29747  0.2500 0.04536 0.29655  0.2500 0.05177 0.29550  0.2500 0.05817 0.29431  0.2500 0.06453 0.29298  0.2500 0.07087 0.29151  0.2500 0.07717 0.28990  0.2500 0.08344 0.28816  0.2500 0.08967 0.28629  0.2500 0.09585 0.28427  0.2500 0.10199 0.28213  0.2500 0.10809 0.27985  0.2500 0.11413 0.27744  0.2500 0.12012 0.27490  0.2500 0.12605 0.27224  0.2500 0.13192 0.26944  0.2500 0.13773 0.26652  0.2500 0.14348 0.26347  0.2500 0.14915 0.26029  0.2500 0.15476 0.25700  0.2500 0.16030 0.25358  0.2500 0.16576 0.25005  0.2500 0.17114 0.24640  0.2500 0.17644 0.24263  0.2500 0.18166 0.23875  0.2500 0.18679 0.23475  0.2500 0.19184 0.23065  0.2500 0.19679 0.22643  0.2500 0.20166 0.22211  0.2500 0.20642 0.21769  0.2500 0.21109 0.21316  0.2500 0.21567 0.20854  0.2500 0.22014 0.20381  0.2500 0.22450 0.19899  0.2500 0.22876 0.19408  0.2500 0.23292 0.18907  0.2500 0.23696 0.18398  0.2500 0.24090 0.17880  0.2500 0.24471 0.17354  0.2500 0.24842 0.16819  0.2500 0.25201 0.16276  0.2500 0.25548 0.15726  0.2500 0.25883 0.15169  0.2500 0.26205 0.14604  0.2500 0.26516 0.14032  0.2500 0.26814 0.13454  0.2500 0.27099 0.12870  0.2500 0.27372 0.12279  0.2500 0.27632 0.11683  0.2500 0.27878 0.11081  0.2500 0.28112 0.10474  0.2500 0.28333 0.09862  0.2500 0.28540 0.09246  0.2500 0.28733 0.08625  0.2500 0.28914 0.08000"/>
  </asset>

  <default>
    <geom contype="0" conaffinity="1" condim="3" friction="1 0.005 0.0001"/>
    <default class="limb">
      <geom type="capsule" size="0.012" rgba="0.25 0.25 0.3 1"/>
    </default>
    <default class="foot">
      <geom type="sphere" size="0.011" density="1300"
            friction="1.2 0.005 0.0001" rgba="0.1 0.1 0.1 1"/>
    </default>
    <default class="hip">
      <joint type="hinge" axis="1 0 0" range="-1.6 1.6" limited="true"
             damping="0.39" armature="0.002"/>
    </default>
    <default class="knee">
      <joint type="hinge" axis="1 0 0" range="-0.2 2.6" limited="true"
             damping="0.13" armature="0.002"/>
    </default>
    <default class="hip_servo">
      <general ctrllimited="true" ctrlrange="-1.45 1.45"
               forcelimited="true" forcerange="-3.8 3.8"
               gaintype="fixed" biastype="affine" gainprm="12.7" biasprm="0 -12.7 -0.13"/>
    </default>
    <default class="knee_servo">
      <general ctrllimited="true" ctrlrange="-0.2 2.6"
               forcelimited="true" forcerange="-6.4 6.4"
               gaintype="fixed" biastype="affine" gainprm="64" biasprm="0 -64 -0.39"/>
    </default>
  </default>

  <worldbody>
    <light name="sun" pos="0 0 4" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="20 20 0.1" contype="1" conaffinity="1" rgba="0.8 0.85 0.8 1"/>
    <body name="shell" pos="0 0 0.3" quat="0 1 0 0">
      <freejoint name="root"/>
      <inertial pos="0 0 0.1638" mass="1.55" diaginertia="0.05628 0.05658 0.09227"/>
      <geom name="shell" type="mesh" mesh="shell" rgba="0.2 0.5 0.85 1"/>
      <site name="imu" pos="0 0 0" size="0.02"/>
      <body name="thigh_fl" pos="0.2 0.269137 0.06">
        <joint name="hip_fl" class="hip"/>
        <geom name="thigh_fl" class="limb" fromto="0 0 0 0 0 -0.12" mass="0.07"/>
        <body name="shin_fl" pos="0 0 -0.12">
          <joint name="knee_fl" class="knee"/>
          <geom name="shin_fl" class="limb" fromto="0 0 0 0 0 -0.12"
                size="0.01" mass="0.035"/>
          <geom name="foot_fl" class="foot" pos="0 0 -0.12"/>
          <site name="foot_fl" pos="0 0 -0.12" size="0.0137"/>
        </body>
      </body>
      <body name="thigh_fr" pos="0.2 -0.269137 0.06">
        <joint name="hip_fr" class="hip"/>
        <geom name="thigh_fr" class="limb" fromto="0 0 0 0 0 -0.12" mass="0.07"/>
        <body name="shin_fr" pos="0 0 -0.12">
          <joint name="knee_fr" class="knee"/>
          <geom name="shin_fr" class="limb" fromto="0 0 0 0 0 -0.12"
                size="0.01" mass="0.035"/>
          <geom name="foot_fr" class="foot" pos="0 0 -0.12"/>
          <site name="foot_fr" pos="0 0 -0.12" size="0.0137"/>
        </body>
      </body>
      <body name="thigh_hl" pos="-0.2 0.269137 0.06">
        <joint name="hip_hl" class="hip"/>
        <geom name="thigh_hl" class="limb" fromto="0 0 0 0 0 -0.12" mass="0.07"/>
        <body name="shin_hl" pos="0 0 -0.12">
          <joint name="knee_hl" class="knee"/>
          <geom name="shin_hl" class="limb" fromto="0 0 0 0 0 -0.12"
                size="0.01" mass="0.035"/>
          <geom name="foot_hl" class="foot" pos="0 0 -0.12"/>
          <site name="foot_hl" pos="0 0 -0.12" size="0.0137"/>
        </body>
      </body>
      <body name="thigh_hr" pos="-0.2 -0.269137 0.06">
        <joint name="hip_hr" class="hip"/>
        <geom name="thigh_hr" class="limb" fromto="0 0 0 0 0 -0.12" mass="0.07"/>
        <body name="shin_hr" pos="0 0 -0.12">
          <joint name="knee_hr" class="knee"/>
          <geom name="shin_hr" class="limb" fromto="0 0 0 0 0 -0.12"
                size="0.01" mass="0.035"/>
          <geom name="foot_hr" class="foot" pos="0 0 -0.12"/>
          <site name="foot_hr" pos="0 0 -0.12" size="0.0137"/>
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
    <key name="inverted" qpos="0 0 0.3 0 1 0 0 0 0 0 0 0 0 0 0"/>
    <key name="standing" qpos="0 0 0.191 1 0 0 0 0 0 0 0 0 0 0 0"/>
  </keyframe>
</mujoco>
