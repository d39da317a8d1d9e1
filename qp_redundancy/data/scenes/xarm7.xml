<!--
  UFactory xArm 7, kinematic model written from the modified Denavit-Hartenberg transforms
  (Craig's convention) of the reference case:

    A_i(q_i) = Rot(x, alpha_i) Tra(x, a_i) Rot(z, q_i) Tra(z, d_i)

  Since Tra(z, d) commutes with Rot(z, q), every body i is placed in its parent at
  pos = (a_i, 0, 0) + Rot(x, alpha_i) (0, 0, d_i), quat = Rot(x, alpha_i), and carries a hinge
  about its local z axis at its origin. Body `linkN` is frame N; the base frame is the world frame.

    l1 = 0.267, l2 = 0.293, l3 = 0.0525, l4 = 0.3512, l5 = 0.1232
    theta1 = 0.2225 rad, theta2 = 0.6646 rad
    l4 sin(theta1) = 0.07749884118708773, l4 cos(theta1) = 0.34254250774853995
    l5 sin(theta2) = 0.07598289981222853, l5 cos(theta2) = 0.09697854884522063

  Collision geometry (names start with "arm_"): a capsule of diameter 0.126 m on every link
  segment of nonzero length (frame 2->3, 3->4, 4->5, 6->7), a sphere of that diameter at the
  shoulder (frame 1/2 origin) and at the wrist (frame 5/6 origin), and a fixed base column.
  Arm geoms have contype=1, conaffinity=2: they collide with obstacles and the floor
  (contype=2, conaffinity=1), never with each other.

  Masses follow the manufacturer's published link masses (kg): 2.382, 1.869, 1.6383, 1.7269,
  1.3561, 1.1973, 0.2; inertias are those of a rod of the link's diameter and length,
  I = m (3 r^2 + L^2) / 12 on every axis. The servos compensate gravity (gravcomp="1"), as the
  arm's controller does; joints have armature 0.1 kg m^2 and damping 1 N m s/rad.
-->
<mujoco model="xarm7">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" integrator="implicitfast"/>

  <!-- The names qp-redundancy uses for this robot when a configuration does not say
       (see qp_redundancy/control/robot.py): end-effector site, collision geoms, start pose. -->
  <custom>
    <text name="qp_redundancy.end_effector.site" data="ee"/>
    <text name="qp_redundancy.collision_geoms" data="arm_*"/>
    <text name="qp_redundancy.start.keyframe" data="init"/>
  </custom>

  <default>
    <joint type="hinge" axis="0 0 1" armature="0.1" damping="1"/>
    <default class="arm_collision">
      <geom contype="1" conaffinity="2" group="3" rgba="0.85 0.85 0.9 1"/>
    </default>
  </default>

  <worldbody>
    <geom name="arm_base" class="arm_collision" type="cylinder" fromto="0 0 0 0 0 0.267" size="0.063"/>
    <body name="link1" pos="0 0 0.267" gravcomp="1">
      <joint name="joint1" range="-6.28319 6.28319"/>
      <inertial pos="0 0 0" mass="2.382" diaginertia="0.00363 0.00363 0.00363"/>
      <geom name="arm_shoulder" class="arm_collision" type="sphere" size="0.063"/>
      <body name="link2" axisangle="1 0 0 -1.5707963267948966" gravcomp="1">
        <joint name="joint2" range="-2.059 2.0944"/>
        <inertial pos="0 -0.1465 0" mass="1.869" diaginertia="0.01523 0.01523 0.01523"/>
        <geom name="arm_upper" class="arm_collision" type="capsule" fromto="0 0 0 0 -0.293 0" size="0.063"/>
        <body name="link3" pos="0 -0.293 0" axisangle="1 0 0 1.5707963267948966" gravcomp="1">
          <joint name="joint3" range="-6.28319 6.28319"/>
          <inertial pos="0.02625 0 0" mass="1.6383" diaginertia="0.00200 0.00200 0.00200"/>
          <geom name="arm_elbow" class="arm_collision" type="capsule" fromto="0 0 0 0.0525 0 0" size="0.063"/>
          <body name="link4" pos="0.0525 0 0" axisangle="1 0 0 1.5707963267948966" gravcomp="1">
            <joint name="joint4" range="-0.19198 3.927"/>
            <inertial pos="0.038749420593543865 -0.171271253874269975 0" mass="1.7269" diaginertia="0.01946 0.01946 0.01946"/>
            <geom name="arm_forearm" class="arm_collision" type="capsule" fromto="0 0 0 0.07749884118708773 -0.34254250774853995 0" size="0.063"/>
            <body name="link5" pos="0.07749884118708773 -0.34254250774853995 0" axisangle="1 0 0 1.5707963267948966" gravcomp="1">
              <joint name="joint5" range="-6.28319 6.28319"/>
              <inertial pos="0 0 0" mass="1.3561" diaginertia="0.00207 0.00207 0.00207"/>
              <geom name="arm_wrist" class="arm_collision" type="sphere" size="0.063"/>
              <body name="link6" axisangle="1 0 0 1.5707963267948966" gravcomp="1">
                <joint name="joint6" range="-1.69297 3.14159"/>
                <inertial pos="0.037991449906114265 0.048489274422610315 0" mass="1.1973" diaginertia="0.00270 0.00270 0.00270"/>
                <geom name="arm_hand" class="arm_collision" type="capsule" fromto="0 0 0 0.07598289981222853 0.09697854884522063 0" size="0.063"/>
                <body name="link7" pos="0.07598289981222853 0.09697854884522063 0" axisangle="1 0 0 -1.5707963267948966" gravcomp="1">
                  <joint name="joint7" range="-6.28319 6.28319"/>
                  <inertial pos="0 0 0" mass="0.2" diaginertia="0.00021 0.00021 0.00021"/>
                  <site name="ee" size="0.01" rgba="1 0.5 0 1"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <!-- Joint servos in velocity mode with a position loop on the integrated target:
         tau = kp (q* - q) + kv (qdot* - qdot), kp = 1000 N m/rad, kv = 400 N m s/rad (chosen:
         the manufacturer does not publish its servo gains; these track the reference line
         within 0.5 mm with the report's gains). Kinematic simulation ignores them. -->
    <position name="act1" joint="joint1" kp="1000" ctrlrange="-6.28319 6.28319"/>
    <position name="act2" joint="joint2" kp="1000" ctrlrange="-2.059 2.0944"/>
    <position name="act3" joint="joint3" kp="1000" ctrlrange="-6.28319 6.28319"/>
    <position name="act4" joint="joint4" kp="1000" ctrlrange="-0.19198 3.927"/>
    <position name="act5" joint="joint5" kp="1000" ctrlrange="-6.28319 6.28319"/>
    <position name="act6" joint="joint6" kp="1000" ctrlrange="-1.69297 3.14159"/>
    <position name="act7" joint="joint7" kp="1000" ctrlrange="-6.28319 6.28319"/>
    <velocity name="vel1" joint="joint1" kv="400"/>
    <velocity name="vel2" joint="joint2" kv="400"/>
    <velocity name="vel3" joint="joint3" kv="400"/>
    <velocity name="vel4" joint="joint4" kv="400"/>
    <velocity name="vel5" joint="joint5" kv="400"/>
    <velocity name="vel6" joint="joint6" kv="400"/>
    <velocity name="vel7" joint="joint7" kv="400"/>
  </actuator>

  <keyframe>
    <key name="init" qpos="0 0.7 0 1.5707963267948966 0 0.8707963267948966 0"
         ctrl="0 0.7 0 1.5707963267948966 0 0.8707963267948966 0 0 0 0 0 0 0 0"/>
  </keyframe>
</mujoco>
