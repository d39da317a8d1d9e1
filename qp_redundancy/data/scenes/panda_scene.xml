<!--
  The Panda (panda.xml) on a floor, lit from above. The obstacles of the shipped experiment
  (experiments/panda_compare.yaml) are declared there, in the configuration, and added to this
  scene when it is loaded: two vertical cylinders ("posts") on the plane x = 0.3, at
  y = +0.28 (post_left) and y = -0.24 (post_right), diameter 0.09 m, 0.8 m tall (centre at
  z = 0.4), standing on the floor. The end effector runs along y at x = 0.5, z = 0.35
  (PA = (0.5, -0.18, 0.35), PB = (0.5, 0.18, 0.35)), so the forearm swings between the posts.
  The posts are placed asymmetrically because the Panda's lower forearm (panda_link5_col_strut)
  is offset to one side: obstacle-blind position IK from the `home` key passes both posts with
  about 2.7 cm to spare, while 5 cm is achievable on the same path using the redundancy.
  The floor collides with the arm (contype=2, conaffinity=1) but is not an obstacle of the
  comparison; the base column starts 1.5 cm above it.
-->
<mujoco model="panda_scene">
  <include file="panda.xml"/>

  <visual>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3"/>
    <global offwidth="1280" offheight="720"/>
  </visual>

  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.2 0.3 0.4" rgb2="0.1 0.2 0.3" width="512" height="512"/>
    <material name="grid" texture="grid" texrepeat="4 4" reflectance="0"/>
  </asset>

  <worldbody>
    <light name="top_light" pos="0.5 0 2.5" dir="0 0 -1"/>
    <geom name="floor" type="plane" size="2 2 0.05" material="grid" contype="2" conaffinity="1"/>
  </worldbody>
</mujoco>
