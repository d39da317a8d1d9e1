<!--
  The reference scenario: the xArm 7 on a floor between two static vertical cylinders on the
  plane x = 0.3, axes 0.4 m apart, diameter 0.1 m, 0.8 m tall (centre at z = 0.4).
  Obstacle geoms are named "obstacle_*" and collide with the arm (contype=2, conaffinity=1);
  the custom text below declares them as the scene's obstacles (labels "red" and "green").
-->
<mujoco model="xarm7_obstacles">
  <include file="xarm7.xml"/>

  <custom>
    <text name="qp_redundancy.obstacles" data="obstacle_*"/>
  </custom>

  <visual>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3"/>
    <global offwidth="1280" offheight="720"/>
  </visual>

  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.2 0.3 0.4" rgb2="0.1 0.2 0.3" width="512" height="512"/>
    <material name="grid" texture="grid" texrepeat="4 4" reflectance="0"/>
  </asset>

  <worldbody>
    <light pos="0.5 0 2.5" dir="0 0 -1"/>
    <geom name="floor" type="plane" size="2 2 0.05" material="grid" contype="2" conaffinity="1"/>
    <geom name="obstacle_red" type="cylinder" pos="0.3 0.2 0.4" size="0.05 0.4"
          contype="2" conaffinity="1" rgba="0.85 0.15 0.15 1"/>
    <geom name="obstacle_green" type="cylinder" pos="0.3 -0.2 0.4" size="0.05 0.4"
          contype="2" conaffinity="1" rgba="0.15 0.75 0.2 1"/>
  </worldbody>
</mujoco>
