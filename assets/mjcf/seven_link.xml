<!-- Seven-link planar biped with flat feet (thesis chapter 4, Table "7-link parameters", after
     the MAHRU robot in 2D).  Body frames sit at the proximal joint; links hang along -z.  Angles
     are counter-clockwise positive in the sagittal (x-z) plane: every hinge turns about -y.
     The thesis table gives no CoM offsets: each CoM is at the middle of its link.
     Values and sources: docs/models.md. -->
<mujoco model="seven_link">
  <include file="common.xml"/>
  <worldbody>
    <light name="sun" pos="0 -2 4" dir="0 0.4 -1" directional="true" castshadow="true"/>
    <!-- The root frame is the hip: rootz is hip height, rooty the absolute trunk angle q9. -->
    <body name="trunk" pos="0 0 0.62">
      <camera name="track" mode="trackcom" pos="0 -3.0 0.0" xyaxes="1 0 0 0 0 1" fovy="45"/>
      <joint name="rootx" type="slide" axis="1 0 0" limited="false" damping="0"/>
      <joint name="rootz" type="slide" axis="0 0 1" limited="false" damping="0"/>
      <joint name="rooty" type="hinge" axis="0 -1 0" limited="false" damping="0"/>
      <!-- thesis: 27.13 kg, 0.5 m, 0.58 kg m^2; CoM at mid-link (not given) -->
      <inertial pos="0 0 0.25" mass="27.13" diaginertia="0.58 0.58 0.058"/>
      <geom name="trunk" type="capsule" fromto="0 0 0.06 0 0 0.5" size="0.06" material="trunk"/>
      <site name="hip" pos="0 0 0"/>
      <site name="trunk_com" pos="0 0 0.25"/>
      <body name="left_femur" pos="0 0 0">
        <!-- hip: femur relative to trunk; + swings the foot forward -->
        <joint name="left_hip" range="-1.5708 2.0944"/>
        <!-- thesis: 3.94 kg, 0.28 m, 0.014 kg m^2; CoM at mid-link (not given) -->
        <inertial pos="0 0 -0.14" mass="3.94" diaginertia="0.014 0.014 0.0014"/>
        <geom name="left_femur" type="capsule" fromto="0 0 -0.03 0 0 -0.25" size="0.03" material="left"/>
        <body name="left_shin" pos="0 0 -0.28">
          <!-- knee: 0 is straight, negative bends (no hyperextension) -->
          <joint name="left_knee" range="-2.618 0"/>
          <!-- thesis: 2.38 kg, 0.28 m, 0.03 kg m^2; CoM at mid-link (not given) -->
          <inertial pos="0 0 -0.14" mass="2.38" diaginertia="0.03 0.03 0.003"/>
          <geom name="left_shin" type="capsule" fromto="0 0 -0.03 0 0 -0.25" size="0.025" material="left"/>
          <site name="left_ankle" pos="0 0 -0.28"/>
          <body name="left_foot" pos="0 0 -0.28">
            <!-- ankle: foot relative to shin; + lifts the toe (dorsiflexion) -->
            <joint name="left_ankle" range="-1.0472 0.7854"/>
            <!-- thesis: 2.86 kg, 0.125 m, 0.01 kg m^2; CoM at the middle of the foot (not given) -->
            <inertial pos="0.0325 0 -0.03" mass="2.86" diaginertia="0.01 0.01 0.001"/>
            <geom name="left_sole" class="visual" type="box" pos="0.0325 0 -0.035" size="0.0625 0.03 0.025" material="foot"/>
            <!-- Contact only through heel and toe spheres, so heel-strike, foot-flat, heel-off
                 and toe-off are told apart by which of the two touches. -->
            <geom name="left_heel" class="foot" type="sphere" pos="-0.03 0 -0.05" size="0.01"/>
            <geom name="left_toe" class="foot" type="sphere" pos="0.095 0 -0.05" size="0.01"/>
            <site name="left_heel" pos="-0.03 0 -0.05" size="0.012"/>
            <site name="left_toe" pos="0.095 0 -0.05" size="0.012"/>
          </body>
        </body>
      </body>
      <body name="right_femur" pos="0 0 0">
        <!-- hip: femur relative to trunk; + swings the foot forward -->
        <joint name="right_hip" range="-1.5708 2.0944"/>
        <!-- thesis: 3.94 kg, 0.28 m, 0.014 kg m^2; CoM at mid-link (not given) -->
        <inertial pos="0 0 -0.14" mass="3.94" diaginertia="0.014 0.014 0.0014"/>
        <geom name="right_femur" type="capsule" fromto="0 0 -0.03 0 0 -0.25" size="0.03" material="right"/>
        <body name="right_shin" pos="0 0 -0.28">
          <!-- knee: 0 is straight, negative bends (no hyperextension) -->
          <joint name="right_knee" range="-2.618 0"/>
          <!-- thesis: 2.38 kg, 0.28 m, 0.03 kg m^2; CoM at mid-link (not given) -->
          <inertial pos="0 0 -0.14" mass="2.38" diaginertia="0.03 0.03 0.003"/>
          <geom name="right_shin" type="capsule" fromto="0 0 -0.03 0 0 -0.25" size="0.025" material="right"/>
          <site name="right_ankle" pos="0 0 -0.28"/>
          <body name="right_foot" pos="0 0 -0.28">
            <!-- ankle: foot relative to shin; + lifts the toe (dorsiflexion) -->
            <joint name="right_ankle" range="-1.0472 0.7854"/>
            <!-- thesis: 2.86 kg, 0.125 m, 0.01 kg m^2; CoM at the middle of the foot (not given) -->
            <inertial pos="0.0325 0 -0.03" mass="2.86" diaginertia="0.01 0.01 0.001"/>
            <geom name="right_sole" class="visual" type="box" pos="0.0325 0 -0.035" size="0.0625 0.03 0.025" material="foot"/>
            <!-- Contact only through heel and toe spheres, so heel-strike, foot-flat, heel-off
                 and toe-off are told apart by which of the two touches. -->
            <geom name="right_heel" class="foot" type="sphere" pos="-0.03 0 -0.05" size="0.01"/>
            <geom name="right_toe" class="foot" type="sphere" pos="0.095 0 -0.05" size="0.01"/>
            <site name="right_heel" pos="-0.03 0 -0.05" size="0.012"/>
            <site name="right_toe" pos="0.095 0 -0.05" size="0.012"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <!-- Limits sized by what walking needs (docs/models.md): a first MuJoCo trial of the
         controller measured hip p1-p99 [-113, 61] Nm (thesis [-50, 20]), knee [-18, 41]
         (thesis [-20, 40]) and small ankle torques with push-off spikes. -->
    <motor name="left_hip" joint="left_hip" ctrlrange="-150 150" forcerange="-150 150"/>
    <motor name="left_knee" joint="left_knee" ctrlrange="-100 100" forcerange="-100 100"/>
    <motor name="left_ankle" joint="left_ankle" ctrlrange="-60 60" forcerange="-60 60"/>
    <motor name="right_hip" joint="right_hip" ctrlrange="-150 150" forcerange="-150 150"/>
    <motor name="right_knee" joint="right_knee" ctrlrange="-100 100" forcerange="-100 100"/>
    <motor name="right_ankle" joint="right_ankle" ctrlrange="-60 60" forcerange="-60 60"/>
  </actuator>
  <sensor>
    <touch name="left_heel_touch" site="left_heel"/>
    <touch name="left_toe_touch" site="left_toe"/>
    <touch name="right_heel_touch" site="right_heel"/>
    <touch name="right_toe_touch" site="right_toe"/>
    <framepos name="trunk_com_pos" objtype="site" objname="trunk_com"/>
    <subtreecom name="com" body="trunk"/>
    <subtreelinvel name="com_vel" body="trunk"/>
  </sensor>
</mujoco>
