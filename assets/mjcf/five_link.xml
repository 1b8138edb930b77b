<!-- Five-link planar biped with point feet (thesis chapter 3, Table "5-link parameters").
     Body frames sit at the proximal joint; each link hangs along -z.  Angles are counter-clockwise
     positive in the sagittal (x-z) plane, as in the thesis: every hinge turns about -y
     (Gymnasium's Walker2d does the same).  Values and sources: docs/models.md. -->
<mujoco model="five_link">
  <include file="common.xml"/>
  <worldbody>
    <light name="sun" pos="0 -2 4" dir="0 0.4 -1" directional="true" castshadow="true"/>
    <!-- The root frame is the hip: rootz is hip height, rooty the absolute trunk angle q5. -->
    <body name="trunk" pos="0 0 0.39">
      <camera name="track" mode="trackcom" pos="0 -2.2 0.1" xyaxes="1 0 0 0 0 1" fovy="45"/>
      <joint name="rootx" type="slide" axis="1 0 0" limited="false" damping="0"/>
      <joint name="rootz" type="slide" axis="0 0 1" limited="false" damping="0"/>
      <joint name="rooty" type="hinge" axis="0 -1 0" limited="false" damping="0"/>
      <!-- thesis: 12.5 kg, 0.42 m, 0.23 kg m^2, CoM 0.21 m from the hip -->
      <inertial pos="0 0 0.21" mass="12.5" diaginertia="0.23 0.23 0.023"/>
      <geom name="trunk" type="capsule" fromto="0 0 0.04 0 0 0.42" size="0.035" material="trunk"/>
      <site name="hip" pos="0 0 0"/>
      <site name="trunk_com" pos="0 0 0.21"/>
      <body name="left_femur" pos="0 0 0">
        <!-- hip: femur relative to trunk; + swings the foot forward -->
        <joint name="left_hip" range="-1.5708 2.0944"/>
        <inertial pos="0 0 -0.13" mass="0.7" diaginertia="0.0045 0.0045 0.00045"/>
        <geom name="left_femur" type="capsule" fromto="0 0 -0.02 0 0 -0.17" size="0.018" material="left"/>
        <body name="left_shin" pos="0 0 -0.19">
          <!-- knee: shin relative to femur; 0 is straight, negative bends (no hyperextension) -->
          <joint name="left_knee" range="-2.618 0"/>
          <inertial pos="0 0 -0.13" mass="0.7" diaginertia="0.0045 0.0045 0.00045"/>
          <geom name="left_shin" type="capsule" fromto="0 0 -0.02 0 0 -0.16" size="0.015" material="left"/>
          <geom name="left_foot" class="foot" type="sphere" pos="0 0 -0.19" size="0.01"/>
          <site name="left_foot" pos="0 0 -0.19" size="0.012"/>
        </body>
      </body>
      <body name="right_femur" pos="0 0 0">
        <joint name="right_hip" range="-1.5708 2.0944"/>
        <inertial pos="0 0 -0.13" mass="0.7" diaginertia="0.0045 0.0045 0.00045"/>
        <geom name="right_femur" type="capsule" fromto="0 0 -0.02 0 0 -0.17" size="0.018" material="right"/>
        <body name="right_shin" pos="0 0 -0.19">
          <joint name="right_knee" range="-2.618 0"/>
          <inertial pos="0 0 -0.13" mass="0.7" diaginertia="0.0045 0.0045 0.00045"/>
          <geom name="right_shin" type="capsule" fromto="0 0 -0.02 0 0 -0.16" size="0.015" material="right"/>
          <geom name="right_foot" class="foot" type="sphere" pos="0 0 -0.19" size="0.01"/>
          <site name="right_foot" pos="0 0 -0.19" size="0.012"/>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <!-- Limits sized by what walking needs (docs/models.md): the thesis's steady ranges are
         hip [-15, 11] Nm and knee [-5, 30] Nm; a first MuJoCo trial saw hip [-29, 12] and
         knee spikes to 65 Nm at touchdown. -->
    <motor name="left_hip" joint="left_hip" ctrlrange="-60 60" forcerange="-60 60"/>
    <motor name="left_knee" joint="left_knee" ctrlrange="-80 80" forcerange="-80 80"/>
    <motor name="right_hip" joint="right_hip" ctrlrange="-60 60" forcerange="-60 60"/>
    <motor name="right_knee" joint="right_knee" ctrlrange="-80 80" forcerange="-80 80"/>
  </actuator>
  <sensor>
    <!-- Normal contact force inside each foot's site volume. -->
    <touch name="left_foot_touch" site="left_foot"/>
    <touch name="right_foot_touch" site="right_foot"/>
    <framepos name="trunk_com_pos" objtype="site" objname="trunk_com"/>
    <subtreecom name="com" body="trunk"/>
    <subtreelinvel name="com_vel" body="trunk"/>
  </sensor>
</mujoco>
