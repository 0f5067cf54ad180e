<!-- Ant-like quadruped: the canonical MuJoCo Ant proportions (torso sphere r=0.25, hips on a 0.283 m
     radius, 0.28 m upper and 0.57 m lower leg links), with IsaacLab's actuation (effort = 0.5 * 15 * a)
     and its 60 Hz control (1/120 s physics step, 2 substeps set by the environment). -->
<mujoco model="quadruped">
  <compiler angle="degree" inertiafromgeom="true" autolimits="true"/>
  <!-- cone and floor margin written out so every engine reads the same contacts: pyramidal is MuJoCo's default
       and what the CPU physics has always used (GPU engines pick another tangent frame for capsule-plane contacts,
       so with pyramidal they drift from MuJoCo C; robot.cone=elliptic agrees across engines). MuJoCo >= 3.5 sums
       the margins of two geoms where 3.3 took the larger: with the floor at 0 and the robot's geoms at 0.01 both
       give 0.01, the margin the model has always had. -->
  <option timestep="0.008333333333333333" integrator="implicitfast" cone="pyramidal"/>
  <default>
    <joint armature="0.1" damping="0.5" limited="true"/>
    <geom contype="1" conaffinity="0" condim="3" density="5.0" friction="1 0.5 0.5" margin="0.01" rgba="0.97 0.38 0.06 1"/>
    <motor ctrllimited="true" ctrlrange="-1 1" gear="7.5"/>
  </default>
  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1=".1 .2 .3" rgb2=".2 .3 .4" width="300" height="300"/>
    <material name="grid" texture="grid" texrepeat="40 40" reflectance=".2"/>
  </asset>
  <worldbody>
    <light name="sun" pos="0 0 5" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="0 0 0.05" material="grid" contype="1" conaffinity="1" friction="1 0.5 0.5" margin="0"/>
    <body name="torso" pos="0 0 0.55">
      <freejoint name="root"/>
      <camera name="track" mode="trackcom" pos="0 -3 1" xyaxes="1 0 0 0 0.3 1"/>
      <geom name="torso_geom" type="sphere" size="0.25"/>
      <site name="imu" pos="0 0 0" size="0.02"/>
      <body name="front_left_leg">
        <geom name="front_left_aux_geom" type="capsule" fromto="0 0 0 0.2 0.2 0" size="0.08"/>
        <body name="front_left_thigh" pos="0.2 0.2 0">
          <joint name="front_left_hip" type="hinge" axis="0 0 1" range="-40 40"/>
          <geom name="front_left_thigh_geom" type="capsule" fromto="0 0 0 0.2 0.2 0" size="0.08"/>
          <body name="front_left_shin" pos="0.2 0.2 0">
            <joint name="front_left_ankle" type="hinge" axis="-1 1 0" range="30 100"/>
            <geom name="front_left_shin_geom" type="capsule" fromto="0 0 0 0.4 0.4 0" size="0.08"/>
            <site name="front_left_foot" pos="0.4 0.4 0" size="0.02"/>
          </body>
        </body>
      </body>
      <body name="front_right_leg">
        <geom name="front_right_aux_geom" type="capsule" fromto="0 0 0 -0.2 0.2 0" size="0.08"/>
        <body name="front_right_thigh" pos="-0.2 0.2 0">
          <joint name="front_right_hip" type="hinge" axis="0 0 1" range="-40 40"/>
          <geom name="front_right_thigh_geom" type="capsule" fromto="0 0 0 -0.2 0.2 0" size="0.08"/>
          <body name="front_right_shin" pos="-0.2 0.2 0">
            <joint name="front_right_ankle" type="hinge" axis="1 1 0" range="-100 -30"/>
            <geom name="front_right_shin_geom" type="capsule" fromto="0 0 0 -0.4 0.4 0" size="0.08"/>
            <site name="front_right_foot" pos="-0.4 0.4 0" size="0.02"/>
          </body>
        </body>
      </body>
      <body name="back_left_leg">
        <geom name="back_left_aux_geom" type="capsule" fromto="0 0 0 -0.2 -0.2 0" size="0.08"/>
        <body name="back_left_thigh" pos="-0.2 -0.2 0">
          <joint name="back_left_hip" type="hinge" axis="0 0 1" range="-40 40"/>
          <geom name="back_left_thigh_geom" type="capsule" fromto="0 0 0 -0.2 -0.2 0" size="0.08"/>
          <body name="back_left_shin" pos="-0.2 -0.2 0">
            <joint name="back_left_ankle" type="hinge" axis="-1 1 0" range="-100 -30"/>
            <geom name="back_left_shin_geom" type="capsule" fromto="0 0 0 -0.4 -0.4 0" size="0.08"/>
            <site name="back_left_foot" pos="-0.4 -0.4 0" size="0.02"/>
          </body>
        </body>
      </body>
      <body name="back_right_leg">
        <geom name="back_right_aux_geom" type="capsule" fromto="0 0 0 0.2 -0.2 0" size="0.08"/>
        <body name="back_right_thigh" pos="0.2 -0.2 0">
          <joint name="back_right_hip" type="hinge" axis="0 0 1" range="-40 40"/>
          <geom name="back_right_thigh_geom" type="capsule" fromto="0 0 0 0.2 -0.2 0" size="0.08"/>
          <body name="back_right_shin" pos="0.2 -0.2 0">
            <joint name="back_right_ankle" type="hinge" axis="1 1 0" range="30 100"/>
            <geom name="back_right_shin_geom" type="capsule" fromto="0 0 0 0.4 -0.4 0" size="0.08"/>
            <site name="back_right_foot" pos="0.4 -0.4 0" size="0.02"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <keyframe>
    <!-- standing pose: torso 0.56 m up, lower legs 57 degrees below horizontal -->
    <key name="home" qpos="0 0 0.56 1 0 0 0  0 1.0  0 -1.0  0 -1.0  0 1.0"/>
  </keyframe>
  <actuator>
    <motor name="front_left_hip" joint="front_left_hip"/>
    <motor name="front_right_hip" joint="front_right_hip"/>
    <motor name="back_left_hip" joint="back_left_hip"/>
    <motor name="back_right_hip" joint="back_right_hip"/>
    <motor name="front_left_ankle" joint="front_left_ankle"/>
    <motor name="front_right_ankle" joint="front_right_ankle"/>
    <motor name="back_left_ankle" joint="back_left_ankle"/>
    <motor name="back_right_ankle" joint="back_right_ankle"/>
  </actuator>
</mujoco>
