<!-- hopper.xml of gymnasium 0.28.1 converted for MuJoCo 3 by tools/convert_models.py; do not edit -->
<mujoco model="hopper">
  <compiler angle="radian" autolimits="true" />
  <option integrator="RK4" />
  <visual>
    <map znear="0.02" />
  </visual>
  <default class="main">
    <joint limited="true" armature="1" damping="1" />
    <geom condim="1" solimp="0.8 0.8 0.01 0.5 2" margin="0.001" material="geom" rgba="0.8 0.6 0.4 1" />
    <general ctrllimited="true" ctrlrange="-0.4 0.4" />
  </default>
  <asset>
    <texture type="skybox" builtin="gradient" rgb1="0.4 0.5 0.6" rgb2="0 0 0" width="100" height="600" />
    <texture type="cube" name="texgeom" builtin="flat" mark="cross" rgb1="0.8 0.6 0.4" rgb2="0.8 0.6 0.4" markrgb="1 1 1" width="127" height="762" />
    <texture type="2d" name="texplane" builtin="checker" rgb1="0 0 0" rgb2="0.8 0.8 0.8" width="100" height="100" />
    <material name="MatPlane" texture="texplane" texrepeat="60 60" specular="1" shininess="1" reflectance="0.5" />
    <material name="geom" texture="texgeom" texuniform="true" />
  </asset>
  <worldbody>
    <geom name="floor" size="20.0 20.0 0.125" type="plane" condim="3" material="MatPlane" rgba="0.8 0.9 0.8 1" />
    <light pos="0 0 1.3" dir="0 0 -1" directional="true" cutoff="100" exponent="1" diffuse="1 1 1" specular="0.1 0.1 0.1" />
    <body name="torso" pos="0.0 0.0 1.25" gravcomp="0">
      <joint name="rootx" pos="0.0 0.0 -1.25" axis="1.0 0.0 0.0" limited="false" type="slide" armature="0" damping="0" />
      <joint name="rootz" pos="0.0 0.0 -1.25" axis="0.0 0.0 1.0" limited="false" type="slide" ref="1.25" armature="0" damping="0" />
      <joint name="rooty" pos="0.0 0.0 0.0" axis="0.0 1.0 0.0" limited="false" armature="0" damping="0" />
      <geom name="torso_geom" size="0.05 0.19999999999999996" type="capsule" friction="0.9 0.005 0.0001" />
      <camera name="track" pos="0.0 -3.0 -0.25" quat="0.7071067811865476 0.7071067811865475 0.0 0.0" mode="trackcom" />
      <body name="thigh" pos="0.0 0.0 -0.19999999999999996" gravcomp="0">
        <joint name="thigh_joint" pos="0.0 0.0 0.0" axis="0.0 -1.0 0.0" range="-2.6179938779914944 0.0" />
        <geom name="thigh_geom" size="0.05 0.22500000000000003" pos="0.0 0.0 -0.2250000000000001" type="capsule" friction="0.9 0.005 0.0001" />
        <body name="leg" pos="0.0 0.0 -0.7000000000000001" gravcomp="0">
          <joint name="leg_joint" pos="0.0 0.0 0.25" axis="0.0 -1.0 0.0" range="-2.6179938779914944 0.0" />
          <geom name="leg_geom" size="0.04 0.25" type="capsule" friction="0.9 0.005 0.0001" />
          <body name="foot" pos="0.13 0.0 -0.35" gravcomp="0">
            <joint name="foot_joint" pos="-0.13 0.0 0.1" axis="0.0 -1.0 0.0" range="-0.7853981633974483 0.7853981633974483" />
            <geom name="foot_geom" size="0.06 0.195" pos="-0.065 0.0 0.1" quat="0.7071067811865476 0.0 -0.7071067811865475 0.0" type="capsule" friction="2 0.005 0.0001" />
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <general joint="thigh_joint" ctrlrange="-1 1" gear="200 0 0 0 0 0" actdim="0" />
    <general joint="leg_joint" ctrlrange="-1 1" gear="200 0 0 0 0 0" actdim="0" />
    <general joint="foot_joint" ctrlrange="-1 1" gear="200 0 0 0 0 0" actdim="0" />
  </actuator>
</mujoco>
