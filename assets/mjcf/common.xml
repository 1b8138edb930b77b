<!-- Shared by five_link.xml and seven_link.xml: simulation options, contact defaults, visuals.
     Values and their sources are listed in docs/models.md. -->
<mujocoinclude>
  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>
  <!-- 1 ms step as the thesis's ODE simulation; Euler is what the first MuJoCo trials used. -->
  <option timestep="0.001" integrator="Euler" gravity="0 0 -9.81"/>
  <size memory="4M"/>
  <visual>
    <global offwidth="640" offheight="480"/>
    <quality shadowsize="2048"/>
    <map znear="0.01"/>
    <headlight ambient="0.4 0.4 0.4" diffuse="0.6 0.6 0.6"/>
  </visual>
  <default>
    <!-- Small viscous joint friction, as the thesis's "small viscous joint friction". -->
    <joint type="hinge" axis="0 -1 0" damping="0.1" limited="true"/>
    <!-- Robot geoms collide only with the terrain (contype 0, conaffinity 1); stiff contact
         (time constant 4 ms, critically damped) stands in for ODE's CFM 1e-5 / ERP 0.9.
         margin and gap stay 0: a non-zero margin with a fine hfield exhausts the contact cap. -->
    <geom contype="0" conaffinity="1" condim="3" friction="1 0.005 0.0001"
          solref="0.004 1" solimp="0.9 0.95 0.001" margin="0" gap="0" group="0"/>
    <site size="0.012" rgba="0.9 0.2 0.2 0" group="3"/>
    <motor ctrllimited="true" forcelimited="true" gear="1"/>
    <default class="visual">
      <geom contype="0" conaffinity="0" group="1"/>
    </default>
  </default>
  <asset>
    <texture name="skybox" type="skybox" builtin="gradient" rgb1="0.55 0.7 0.9" rgb2="0.1 0.15 0.25"
             width="256" height="256"/>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.35 0.4 0.35" rgb2="0.45 0.5 0.45"
             width="256" height="256" mark="edge" markrgb="0.2 0.25 0.2"/>
    <material name="terrain" texture="grid" texrepeat="40 1" texuniform="false" reflectance="0.05"/>
    <material name="trunk" rgba="0.85 0.85 0.8 1"/>
    <material name="left" rgba="0.2 0.45 0.85 1"/>
    <material name="right" rgba="0.9 0.5 0.15 1"/>
    <material name="foot" rgba="0.15 0.15 0.15 1"/>
  </asset>
</mujocoinclude>
