<!-- tactile-glances: the common part of every scene (options, defaults, table, lights, camera).
     Included by arm.xml and floating.xml. Table top at z = 0; the object is centred over x = y = 0.
     Units: metres, kilograms, seconds, radians.

     Collision bits: environment (table, object) contype=1 conaffinity=3; robot contype=2 conaffinity=1.
     So robot-environment and object-table pairs collide, robot-robot pairs do not (no self-collision). -->
<mujoco model="tactile-glances-table">
  <compiler angle="radian" autolimits="true"/>
  <!-- 2 ms steps, implicitfast (integrates the servos' kv implicitly), elliptic cones with impratio 10
       (no slip while the fingertip presses), Newton solver. Contact solref 4 ms = 2 x timestep: the
       stiffest contact the step resolves; with solimp 0.95-0.99 a 5 mm sphere sinks < 0.1 mm at 1 N. -->
  <option timestep="0.002" integrator="implicitfast" cone="elliptic" impratio="10" solver="Newton"
          iterations="50" tolerance="1e-8" gravity="0 0 -9.81"/>
  <size memory="20M"/>
  <visual>
    <global offwidth="640" offheight="480"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.5 0.5 0.5"/>
  </visual>
  <default>
    <geom solref="0.004 1" solimp="0.95 0.99 0.0005 0.5 2" condim="3" friction="0.8 0.005 0.0001" margin="0"/>
    <joint armature="0.05" damping="2"/>
    <default class="env">
      <geom contype="1" conaffinity="3" group="0"/>
    </default>
    <default class="robot">
      <geom contype="2" conaffinity="1" group="1" rgba="0.75 0.75 0.8 1"/>
    </default>
    <default class="visual">
      <geom contype="0" conaffinity="0" group="2" density="0"/>
    </default>
  </default>
  <worldbody>
    <light name="key" pos="0.3 -0.6 1.2" dir="-0.25 0.5 -1" directional="true"/>
    <camera name="overview" pos="0.45 -0.55 0.45" xyaxes="0.77 0.64 0 -0.33 0.4 0.85"/>
    <!-- 1.4 m x 1.0 m table, 5 cm thick, top at z = 0 -->
    <geom name="table" class="env" type="box" size="0.7 0.5 0.025" pos="-0.2 0 -0.025" rgba="0.55 0.45 0.35 1"/>
  </worldbody>
</mujoco>
