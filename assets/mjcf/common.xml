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
    <!-- Small viscous joint friction (the thesis: "small viscous joint friction", no value).
         1 N m s/rad: with 0.1 a collapsed robot lying on its trunk chatters without settling. -->
    <joint type="hinge" axis="0 -1 0" damping="1.0" limited="true"/>
    <!-- Robot geoms collide only with the terrain (contype 0, conaffinity 1).  Feet (class
         "foot", priority 0) take the terrain geom's contact: time constant 4 ms, critically
         damped, impedance 0.9-0.99 over 1 mm, standing in for ODE's stiff CFM 1e-5 / ERP 0.9.
         The other links (priority 2, above the terrain's 1) use a stiffer 3 ms contact so a
         fallen 45 kg robot does not sink more than a few mm.  margin and gap stay 0: a
         non-zero margin with a fine hfield exhausts the contact cap. -->
    <geom contype="0" conaffinity="1" condim="3" friction="1 0.005 0.0001" priority="2"
          solref="0.003 1" solimp="0.95 0.99 0.001" margin="0" gap="0" group="0"/>
    <site size="0.012" rgba="0.9 0.2 0.2 0" group="3"/>
    <motor ctrllimited="true" forcelimited="true" gear="1"/>
    <default class="foot">
      <geom priority="0" material="foot"/>
    </default>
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
