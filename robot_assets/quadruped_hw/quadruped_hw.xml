<mujoco model="quadruped_hw">
  <compiler autolimits="true" angle="radian"/>
  <option timestep="0.0083333333" integrator="implicitfast"/>
  <default>
    <default class="/">
      <joint armature="0.005" damping="0.05"/>
      <geom contype="1" conaffinity="0" condim="3" friction="1 0.5 0.5" density="1240"/>
      <motor ctrlrange="-1 1" gear="3"/>
    </default>
  </default>
  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.1 0.2 0.3" rgb2="0.2 0.3 0.4" width="300" height="300"/>
    <material name="grid" class="/" texture="grid" texrepeat="40 40" reflectance="0.2"/>
  </asset>
  <worldbody>
    <light name="sun" class="/" directional="true" pos="0 0 5" dir="0 0 -1"/>
    <geom name="floor" class="/" type="plane" contype="1" conaffinity="1" size="0 0 0.05" material="grid"/>
    <body name="torso" pos="0 0 0.13">
      <freejoint name="root"/>
      <geom name="torso_geom" class="/" type="cylinder" size="0.08 0.015" density="600"/>
      <site name="imu" class="/" size="0.01" pos="0 0 0"/>
      <body name="front_left_thigh" pos="0.06363961 0.06363961 0">
        <joint name="front_left_hip" class="/" type="hinge" axis="0 0 1" range="-1.0471976 1.0471976"/>
        <geom name="front_left_thigh_geom" class="/" type="capsule" size="0.012" fromto="0 0 0 0.056568542 0.056568542 0"/>
        <body name="front_left_shin" pos="0.056568542 0.056568542 0">
          <joint name="front_left_ankle" class="/" type="hinge" axis="-1 1 0" range="0.17453293 1.9198622"/>
          <geom name="front_left_shin_geom" class="/" type="capsule" size="0.01" fromto="0 0 0 0.11313708 0.11313708 0"/>
          <site name="front_left_foot" class="/" size="0.01" pos="0.11313708 0.11313708 0"/>
        </body>
      </body>
      <body name="front_right_thigh" pos="-0.06363961 0.06363961 0">
        <joint name="front_right_hip" class="/" type="hinge" axis="0 0 1" range="-1.0471976 1.0471976"/>
        <geom name="front_right_thigh_geom" class="/" type="capsule" size="0.012" fromto="0 0 0 -0.056568542 0.056568542 0"/>
        <body name="front_right_shin" pos="-0.056568542 0.056568542 0">
          <joint name="front_right_ankle" class="/" type="hinge" axis="1 1 0" range="-1.9198622 -0.17453293"/>
          <geom name="front_right_shin_geom" class="/" type="capsule" size="0.01" fromto="0 0 0 -0.11313708 0.11313708 0"/>
          <site name="front_right_foot" class="/" size="0.01" pos="-0.11313708 0.11313708 0"/>
        </body>
      </body>
      <body name="back_left_thigh" pos="-0.06363961 -0.06363961 0">
        <joint name="back_left_hip" class="/" type="hinge" axis="0 0 1" range="-1.0471976 1.0471976"/>
        <geom name="back_left_thigh_geom" class="/" type="capsule" size="0.012" fromto="0 0 0 -0.056568542 -0.056568542 0"/>
        <body name="back_left_shin" pos="-0.056568542 -0.056568542 0">
          <joint name="back_left_ankle" class="/" type="hinge" axis="-1 1 0" range="-1.9198622 -0.17453293"/>
          <geom name="back_left_shin_geom" class="/" type="capsule" size="0.01" fromto="0 0 0 -0.11313708 -0.11313708 0"/>
          <site name="back_left_foot" class="/" size="0.01" pos="-0.11313708 -0.11313708 0"/>
        </body>
      </body>
      <body name="back_right_thigh" pos="0.06363961 -0.06363961 0">
        <joint name="back_right_hip" class="/" type="hinge" axis="0 0 1" range="-1.0471976 1.0471976"/>
        <geom name="back_right_thigh_geom" class="/" type="capsule" size="0.012" fromto="0 0 0 0.056568542 -0.056568542 0"/>
        <body name="back_right_shin" pos="0.056568542 -0.056568542 0">
          <joint name="back_right_ankle" class="/" type="hinge" axis="1 1 0" range="0.17453293 1.9198622"/>
          <geom name="back_right_shin_geom" class="/" type="capsule" size="0.01" fromto="0 0 0 0.11313708 -0.11313708 0"/>
          <site name="back_right_foot" class="/" size="0.01" pos="0.11313708 -0.11313708 0"/>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="front_left_hip" class="/" joint="front_left_hip"/>
    <motor name="front_right_hip" class="/" joint="front_right_hip"/>
    <motor name="back_left_hip" class="/" joint="back_left_hip"/>
    <motor name="back_right_hip" class="/" joint="back_right_hip"/>
    <motor name="front_left_ankle" class="/" joint="front_left_ankle"/>
    <motor name="front_right_ankle" class="/" joint="front_right_ankle"/>
    <motor name="back_left_ankle" class="/" joint="back_left_ankle"/>
    <motor name="back_right_ankle" class="/" joint="back_right_ankle"/>
  </actuator>
  <keyframe>
    <key name="home" qpos="0 0 0.13 1 0 0 0 0 0.9 0 -0.9 0 -0.9 0 0.9"/>
  </keyframe>
</mujoco>
