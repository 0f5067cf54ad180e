<mujoco model="hexapod">
  <compiler autolimits="true" angle="radian"/>
  <option timestep="0.0083333333" integrator="implicitfast" cone="pyramidal"/>
  <default>
    <default class="/">
      <joint armature="0.1" damping="0.5"/>
      <geom contype="1" conaffinity="0" condim="3" rgba="0.2 0.5 0.8 1" friction="1 0.5 0.5" density="5"/>
      <motor ctrlrange="-1 1" gear="7.5"/>
    </default>
  </default>
  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.1 0.2 0.3" rgb2="0.2 0.3 0.4" width="300" height="300"/>
    <material name="grid" class="/" texture="grid" texrepeat="40 40" reflectance="0.2"/>
  </asset>
  <worldbody>
    <light name="sun" class="/" directional="true" pos="0 0 5" dir="0 0 -1"/>
    <geom name="floor" class="/" type="plane" contype="1" conaffinity="1" size="0 0 0.05" material="grid" margin="0"/>
    <body name="torso" pos="0 0 0.26">
      <freejoint name="root"/>
      <camera name="track" class="/" mode="trackcom" pos="0 -2.5 1" xyaxes="1 0 0 0 0.3 1"/>
      <geom name="torso_geom" class="/" type="ellipsoid" size="0.2 0.15 0.04" density="200"/>
      <site name="imu" class="/" size="0.02" pos="0 0 0"/>
      <body name="front_right_coxa_link" pos="0.14142136 -0.10606602 0">
        <joint name="front_right_coxa" class="/" type="hinge" axis="0 0 1" range="-0.6981317 0.6981317"/>
        <geom name="front_right_coxa_geom" class="/" type="capsule" size="0.04" fromto="0 0 0 0.056568542 -0.056568542 0"/>
        <body name="front_right_femur_link" pos="0.056568542 -0.056568542 0">
          <joint name="front_right_femur" class="/" type="hinge" axis="-0.70710678 -0.70710678 0" range="-1.0471976 1.3962634"/>
          <geom name="front_right_femur_geom" class="/" type="capsule" size="0.035" fromto="0 0 0 0.14142136 -0.14142136 0"/>
          <body name="front_right_tibia_link" pos="0.14142136 -0.14142136 0">
            <joint name="front_right_tibia" class="/" type="hinge" axis="0.70710678 0.70710678 0" range="0.34906585 2.0943951"/>
            <geom name="front_right_tibia_geom" class="/" type="capsule" size="0.03" fromto="0 0 0 0.21213203 -0.21213203 0"/>
            <site name="front_right_foot" class="/" size="0.02" pos="0.21213203 -0.21213203 0"/>
          </body>
        </body>
      </body>
      <body name="front_left_coxa_link" pos="0.14142136 0.10606602 0">
        <joint name="front_left_coxa" class="/" type="hinge" axis="0 0 1" range="-0.6981317 0.6981317"/>
        <geom name="front_left_coxa_geom" class="/" type="capsule" size="0.04" fromto="0 0 0 0.056568542 0.056568542 0"/>
        <body name="front_left_femur_link" pos="0.056568542 0.056568542 0">
          <joint name="front_left_femur" class="/" type="hinge" axis="0.70710678 -0.70710678 0" range="-1.0471976 1.3962634"/>
          <geom name="front_left_femur_geom" class="/" type="capsule" size="0.035" fromto="0 0 0 0.14142136 0.14142136 0"/>
          <body name="front_left_tibia_link" pos="0.14142136 0.14142136 0">
            <joint name="front_left_tibia" class="/" type="hinge" axis="-0.70710678 0.70710678 0" range="0.34906585 2.0943951"/>
            <geom name="front_left_tibia_geom" class="/" type="capsule" size="0.03" fromto="0 0 0 0.21213203 0.21213203 0"/>
            <site name="front_left_foot" class="/" size="0.02" pos="0.21213203 0.21213203 0"/>
          </body>
        </body>
      </body>
      <body name="middle_left_coxa_link" pos="1.2246468e-17 0.15 0">
        <joint name="middle_left_coxa" class="/" type="hinge" axis="0 0 1" range="-0.6981317 0.6981317"/>
        <geom name="middle_left_coxa_geom" class="/" type="capsule" size="0.04" fromto="0 0 0 4.8985872e-18 0.08 0"/>
        <body name="middle_left_femur_link" pos="4.8985872e-18 0.08 0">
          <joint name="middle_left_femur" class="/" type="hinge" axis="1 -6.123234e-17 0" range="-1.0471976 1.3962634"/>
          <geom name="middle_left_femur_geom" class="/" type="capsule" size="0.035" fromto="0 0 0 1.2246468e-17 0.2 0"/>
          <body name="middle_left_tibia_link" pos="1.2246468e-17 0.2 0">
            <joint name="middle_left_tibia" class="/" type="hinge" axis="-1 6.123234e-17 0" range="0.34906585 2.0943951"/>
            <geom name="middle_left_tibia_geom" class="/" type="capsule" size="0.03" fromto="0 0 0 1.8369702e-17 0.3 0"/>
            <site name="middle_left_foot" class="/" size="0.02" pos="1.8369702e-17 0.3 0"/>
          </body>
        </body>
      </body>
      <body name="back_left_coxa_link" pos="-0.14142136 0.10606602 0">
        <joint name="back_left_coxa" class="/" type="hinge" axis="0 0 1" range="-0.6981317 0.6981317"/>
        <geom name="back_left_coxa_geom" class="/" type="capsule" size="0.04" fromto="0 0 0 -0.056568542 0.056568542 0"/>
        <body name="back_left_femur_link" pos="-0.056568542 0.056568542 0">
          <joint name="back_left_femur" class="/" type="hinge" axis="0.70710678 0.70710678 0" range="-1.0471976 1.3962634"/>
          <geom name="back_left_femur_geom" class="/" type="capsule" size="0.035" fromto="0 0 0 -0.14142136 0.14142136 0"/>
          <body name="back_left_tibia_link" pos="-0.14142136 0.14142136 0">
            <joint name="back_left_tibia" class="/" type="hinge" axis="-0.70710678 -0.70710678 0" range="0.34906585 2.0943951"/>
            <geom name="back_left_tibia_geom" class="/" type="capsule" size="0.03" fromto="0 0 0 -0.21213203 0.21213203 0"/>
            <site name="back_left_foot" class="/" size="0.02" pos="-0.21213203 0.21213203 0"/>
          </body>
        </body>
      </body>
      <body name="back_right_coxa_link" pos="-0.14142136 -0.10606602 0">
        <joint name="back_right_coxa" class="/" type="hinge" axis="0 0 1" range="-0.6981317 0.6981317"/>
        <geom name="back_right_coxa_geom" class="/" type="capsule" size="0.04" fromto="0 0 0 -0.056568542 -0.056568542 0"/>
        <body name="back_right_femur_link" pos="-0.056568542 -0.056568542 0">
          <joint name="back_right_femur" class="/" type="hinge" axis="-0.70710678 0.70710678 0" range="-1.0471976 1.3962634"/>
          <geom name="back_right_femur_geom" class="/" type="capsule" size="0.035" fromto="0 0 0 -0.14142136 -0.14142136 0"/>
          <body name="back_right_tibia_link" pos="-0.14142136 -0.14142136 0">
            <joint name="back_right_tibia" class="/" type="hinge" axis="0.70710678 -0.70710678 0" range="0.34906585 2.0943951"/>
            <geom name="back_right_tibia_geom" class="/" type="capsule" size="0.03" fromto="0 0 0 -0.21213203 -0.21213203 0"/>
            <site name="back_right_foot" class="/" size="0.02" pos="-0.21213203 -0.21213203 0"/>
          </body>
        </body>
      </body>
      <body name="middle_right_coxa_link" pos="1.2246468e-17 -0.15 0">
        <joint name="middle_right_coxa" class="/" type="hinge" axis="0 0 1" range="-0.6981317 0.6981317"/>
        <geom name="middle_right_coxa_geom" class="/" type="capsule" size="0.04" fromto="0 0 0 4.8985872e-18 -0.08 0"/>
        <body name="middle_right_femur_link" pos="4.8985872e-18 -0.08 0">
          <joint name="middle_right_femur" class="/" type="hinge" axis="-1 -6.123234e-17 0" range="-1.0471976 1.3962634"/>
          <geom name="middle_right_femur_geom" class="/" type="capsule" size="0.035" fromto="0 0 0 1.2246468e-17 -0.2 0"/>
          <body name="middle_right_tibia_link" pos="1.2246468e-17 -0.2 0">
            <joint name="middle_right_tibia" class="/" type="hinge" axis="1 6.123234e-17 0" range="0.34906585 2.0943951"/>
            <geom name="middle_right_tibia_geom" class="/" type="capsule" size="0.03" fromto="0 0 0 1.8369702e-17 -0.3 0"/>
            <site name="middle_right_foot" class="/" size="0.02" pos="1.8369702e-17 -0.3 0"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="front_right_coxa" class="/" joint="front_right_coxa"/>
    <motor name="front_left_coxa" class="/" joint="front_left_coxa"/>
    <motor name="middle_left_coxa" class="/" joint="middle_left_coxa"/>
    <motor name="back_left_coxa" class="/" joint="back_left_coxa"/>
    <motor name="back_right_coxa" class="/" joint="back_right_coxa"/>
    <motor name="middle_right_coxa" class="/" joint="middle_right_coxa"/>
    <motor name="front_right_femur" class="/" joint="front_right_femur"/>
    <motor name="front_left_femur" class="/" joint="front_left_femur"/>
    <motor name="middle_left_femur" class="/" joint="middle_left_femur"/>
    <motor name="back_left_femur" class="/" joint="back_left_femur"/>
    <motor name="back_right_femur" class="/" joint="back_right_femur"/>
    <motor name="middle_right_femur" class="/" joint="middle_right_femur"/>
    <motor name="front_right_tibia" class="/" joint="front_right_tibia"/>
    <motor name="front_left_tibia" class="/" joint="front_left_tibia"/>
    <motor name="middle_left_tibia" class="/" joint="middle_left_tibia"/>
    <motor name="back_left_tibia" class="/" joint="back_left_tibia"/>
    <motor name="back_right_tibia" class="/" joint="back_right_tibia"/>
    <motor name="middle_right_tibia" class="/" joint="middle_right_tibia"/>
  </actuator>
  <keyframe>
    <key name="home" qpos="0 0 0.26 1 0 0 0 0 0.35 1.55 0 0.35 1.55 0 0.35 1.55 0 0.35 1.55 0 0.35 1.55 0 0.35 1.55"/>
  </keyframe>
</mujoco>
