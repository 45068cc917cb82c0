<!-- tactile-glances: floating fingertip. A free 5 g sphere that follows a mocap target through a weld,
     for comparisons without the arm's reachability limits. Gravity-compensated, so the weld only
     carries contact forces. Fingertip radius is set at assembly (sim/scene.py), default 5 mm. -->
<mujoco model="tactile-glances-floating">
  <include file="table.xml"/>
  <worldbody>
    <body name="tip_target" mocap="true" pos="0 0 0.5">
      <geom class="visual" type="sphere" size="0.002" rgba="0 1 0 0.3"/>
    </body>
    <body name="tip_body" pos="0 0 0.5" gravcomp="1">
      <joint name="tip_free" type="free" damping="0" armature="0"/>
      <geom name="tip" class="robot" type="sphere" size="0.005" mass="0.005" rgba="0.9 0.2 0.2 1"/>
      <!-- stylus drawn for the renders only: the floating fingertip is the sphere alone -->
      <geom name="stylus_visual" class="visual" type="capsule" fromto="0 0 -0.06 0 0 -0.006" size="0.003"/>
      <site name="tip_site" type="sphere" size="0.0055" rgba="1 0 0 0"/>
    </body>
  </worldbody>
  <equality>
    <!-- relpose from qpos0 (both bodies start at the same pose). A compliant weld, in the direct
         "-stiffness -damping" solref format with impedance 0.5: a mocap body has no velocity, so the
         weld's damping makes the fingertip lag (B v / K = 0.5 mm at 4 cm/s); blocked, it presses with
         ~0.6 N/mm, and the 5 g sphere's impact is ~0.2 N. A stiff weld (impedance 0.95, 10 ms) would
         press with d/(1-d) = 19 times the force and hit the 0.5 N threshold at 60+ N. -->
    <weld name="tip_weld" body1="tip_target" body2="tip_body" solref="-60000 -750" solimp="0.5 0.5 0.001 0.5 2"/>
  </equality>
  <sensor>
    <touch name="tip_touch" site="tip_site"/>
  </sensor>
</mujoco>
