<!--
  Franka Emika Panda (7 DOF), mesh-free kinematic model written from the modified
  Denavit-Hartenberg parameters (Craig's convention) published by Franka Emika in the FCI
  documentation, "Robot and interface specifications" (frankaemika.github.io/docs/
  control_parameters.html, "Denavit-Hartenberg parameters"). Each row i gives the transform
  from frame i-1 to frame i:

    A_i(q_i) = Rot(x, alpha_i) Tra(x, a_i) Rot(z, q_i) Tra(z, d_i)

      i   a_i (m)   d_i (m)   alpha_i (rad)   theta_i
      1   0         0.333     0               q1
      2   0         0         -pi/2           q2
      3   0         0.316     pi/2            q3
      4   0.0825    0         pi/2            q4
      5   -0.0825   0.384     -pi/2           q5
      6   0         0         pi/2            q6
      7   0.088     0         pi/2            q7
      F   0         0.107     0               0     (flange)

  Since Tra(z, d) commutes with Rot(z, q), every body i is placed in its parent at
  pos = (a_i, 0, 0) + Rot(x, alpha_i) (0, 0, d_i), quat = Rot(x, alpha_i), and carries a hinge
  about its local z axis at its origin. Body `panda_linkN` is D-H frame N (these frames coincide
  with the link frames of Franka's URDF, franka_description); the base frame is the world frame.
  The end-effector site `attachment_site` is the flange, d_F = 0.107 m past frame 7 along z7,
  same orientation as frame 7. No hand is modelled (a Franka Hand would put its TCP a further
  0.1034 m along z, rotated -pi/4 about z; not used here).

  Joint ranges (rad), same documentation page ("Limits for Panda", joint space):
    q1 [-2.8973, 2.8973]  q2 [-1.7628, 1.7628]  q3 [-2.8973, 2.8973]  q4 [-3.0718, -0.0698]
    q5 [-2.8973, 2.8973]  q6 [-0.0175, 3.7525]  q7 [-2.8973, 2.8973]
  Maximum joint speeds (rad/s), same table: 2.1750 (joints 1-4), 2.6100 (joints 5-7). MJCF has
  no per-joint speed limit, so they are stored in the custom numeric `max_joint_velocity`.
  (These are the Panda figures; the later Franka Research 3 has different limits.)

  Collision geometry (names `panda_linkN_col*`): capsules of radius 0.06 m on the shoulder, upper
  arm, elbow and forearm, 0.05 / 0.045 m at the wrist and flange, 0.035 m on the slim lower
  forearm strut. These are APPROXIMATIONS shaped after the coarse capsule collision model of
  franka_description (radius ~0.06 m on links 1-5) as remembered, not copied from it or from
  meshes. Arm geoms have contype=1, conaffinity=2: they collide with obstacles and the floor
  (contype=2, conaffinity=1), never with each other. The fixed base column `panda_link0_col`
  starts 0.015 m above the floor so no arm geom touches it.

  Masses (kg), APPROXIMATE, from the dynamic identification of Gaz, Cognetti, Oliva, Robuffo
  Giordano, De Luca, "Dynamic Identification of the Franka Emika Panda Robot With Retrieval of
  Feasible Parameters Using Penalty-Based Optimization", IEEE RA-L 4(4), 2019:
    4.97, 0.65, 3.23, 3.59, 1.23, 1.67, 0.74 (links 1-7).
  Centres of mass are placed at the midpoint of each link's main capsule (NOT the identified
  ones); inertias are those of a rod of the capsule's radius r and length L,
  I = m (3 r^2 + L^2) / 12 on every axis. Gravity is compensated (gravcomp="1") as Franka's
  controller does; joints have armature 0.1 kg m^2 and damping 1 N m s/rad (chosen, not published).
-->
<mujoco model="panda">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" integrator="implicitfast"/>

  <custom>
    <numeric name="max_joint_velocity" data="2.1750 2.1750 2.1750 2.1750 2.6100 2.6100 2.6100"/>
  </custom>

  <default>
    <joint type="hinge" axis="0 0 1" armature="0.1" damping="1"/>
    <default class="panda_collision">
      <geom type="capsule" contype="1" conaffinity="2" group="3" rgba="0.92 0.92 0.95 1"/>
    </default>
  </default>

  <worldbody>
    <body name="panda_link0">
      <geom name="panda_link0_col" class="panda_collision" type="cylinder" fromto="0 0 0.015 0 0 0.14" size="0.09"/>
      <body name="panda_link1" pos="0 0 0.333" gravcomp="1">
        <joint name="panda_joint1" range="-2.8973 2.8973"/>
        <inertial pos="0 0 -0.1" mass="4.97" diaginertia="0.02104 0.02104 0.02104"/>
        <geom name="panda_link1_col" class="panda_collision" fromto="0 0 -0.2 0 0 0" size="0.06"/>
        <body name="panda_link2" axisangle="1 0 0 -1.5707963267948966" gravcomp="1">
          <joint name="panda_joint2" range="-1.7628 1.7628"/>
          <inertial pos="0 -0.06 0" mass="0.65" diaginertia="0.00137 0.00137 0.00137"/>
          <geom name="panda_link2_col_shoulder" class="panda_collision" fromto="0 0 -0.06 0 0 0.06" size="0.06"/>
          <geom name="panda_link2_col" class="panda_collision" fromto="0 0 0 0 -0.12 0" size="0.06"/>
          <body name="panda_link3" pos="0 -0.316 0" axisangle="1 0 0 1.5707963267948966" gravcomp="1">
            <joint name="panda_joint3" range="-2.8973 2.8973"/>
            <inertial pos="0 0 -0.1" mass="3.23" diaginertia="0.01367 0.01367 0.01367"/>
            <geom name="panda_link3_col" class="panda_collision" fromto="0 0 -0.2 0 0 0" size="0.06"/>
            <geom name="panda_link3_col_elbow" class="panda_collision" fromto="0 0 0 0.0825 0 0" size="0.06"/>
            <body name="panda_link4" pos="0.0825 0 0" axisangle="1 0 0 1.5707963267948966" gravcomp="1">
              <joint name="panda_joint4" range="-3.0718 -0.0698"/>
              <inertial pos="-0.04125 0.05 0" mass="3.59" diaginertia="0.00826 0.00826 0.00826"/>
              <geom name="panda_link4_col_elbow" class="panda_collision" fromto="0 0 -0.055 0 0 0.055" size="0.06"/>
              <geom name="panda_link4_col" class="panda_collision" fromto="0 0 0 -0.0825 0.1 0" size="0.06"/>
              <body name="panda_link5" pos="-0.0825 0.384 0" axisangle="1 0 0 -1.5707963267948966" gravcomp="1">
                <joint name="panda_joint5" range="-2.8973 2.8973"/>
                <inertial pos="0 0 -0.24" mass="1.23" diaginertia="0.00312 0.00312 0.00312"/>
                <geom name="panda_link5_col" class="panda_collision" fromto="0 0 -0.31 0 0 -0.17" size="0.06"/>
                <geom name="panda_link5_col_strut" class="panda_collision" fromto="0 0.06 -0.17 0 0.06 -0.03" size="0.035"/>
                <body name="panda_link6" axisangle="1 0 0 1.5707963267948966" gravcomp="1">
                  <joint name="panda_joint6" range="-0.0175 3.7525"/>
                  <inertial pos="0.044 0 0" mass="1.67" diaginertia="0.00192 0.00192 0.00192"/>
                  <geom name="panda_link6_col_wrist" class="panda_collision" fromto="0 0 -0.07 0 0 0.01" size="0.05"/>
                  <geom name="panda_link6_col" class="panda_collision" fromto="0 0 0 0.088 0 0" size="0.045"/>
                  <body name="panda_link7" pos="0.088 0 0" axisangle="1 0 0 1.5707963267948966" gravcomp="1">
                    <joint name="panda_joint7" range="-2.8973 2.8973"/>
                    <inertial pos="0 0 0.005" mass="0.74" diaginertia="0.00112 0.00112 0.00112"/>
                    <geom name="panda_link7_col" class="panda_collision" fromto="0 0 -0.05 0 0 0.06" size="0.045"/>
                    <site name="attachment_site" pos="0 0 0.107" size="0.01" rgba="1 0.5 0 1"/>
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
    <!-- Joint servos in velocity mode with a position loop on the integrated target:
         tau = kp (q* - q) + kv (qdot* - qdot), kp = 1000 N m/rad, kv = 400 N m s/rad (chosen,
         as for the xArm model: Franka does not publish its joint-controller gains).
         Kinematic simulation ignores them. ctrlrange = joint range. -->
    <position name="panda_pos1" joint="panda_joint1" kp="1000" ctrlrange="-2.8973 2.8973"/>
    <position name="panda_pos2" joint="panda_joint2" kp="1000" ctrlrange="-1.7628 1.7628"/>
    <position name="panda_pos3" joint="panda_joint3" kp="1000" ctrlrange="-2.8973 2.8973"/>
    <position name="panda_pos4" joint="panda_joint4" kp="1000" ctrlrange="-3.0718 -0.0698"/>
    <position name="panda_pos5" joint="panda_joint5" kp="1000" ctrlrange="-2.8973 2.8973"/>
    <position name="panda_pos6" joint="panda_joint6" kp="1000" ctrlrange="-0.0175 3.7525"/>
    <position name="panda_pos7" joint="panda_joint7" kp="1000" ctrlrange="-2.8973 2.8973"/>
    <velocity name="panda_vel1" joint="panda_joint1" kv="400"/>
    <velocity name="panda_vel2" joint="panda_joint2" kv="400"/>
    <velocity name="panda_vel3" joint="panda_joint3" kv="400"/>
    <velocity name="panda_vel4" joint="panda_joint4" kv="400"/>
    <velocity name="panda_vel5" joint="panda_joint5" kv="400"/>
    <velocity name="panda_vel6" joint="panda_joint6" kv="400"/>
    <velocity name="panda_vel7" joint="panda_joint7" kv="400"/>
  </actuator>

  <keyframe>
    <!-- The usual Panda "ready" pose (franka_ros / libfranka examples). -->
    <key name="home" qpos="0 -0.785 0 -2.356 0 1.571 0.785"
         ctrl="0 -0.785 0 -2.356 0 1.571 0.785 0 0 0 0 0 0 0"/>
  </keyframe>
</mujoco>
