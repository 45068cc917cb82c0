<!-- tactile-glances: a 6-DoF anthropomorphic arm (small-cobot proportions) with a stylus and a
     spherical fingertip. Joints: base yaw (z), shoulder pitch (y), elbow pitch (y), forearm roll (z),
     wrist pitch (y), flange roll (z); the last three axes meet at the wrist centre (spherical wrist).
     At q = 0 the arm points straight up. Link lengths (UR5e-like): shoulder height 0.16 m, upper arm
     0.42 m, forearm 0.39 m, wrist centre to flange 0.075 m, stylus 0.095 m: the fingertip is 0.17 m
     from the wrist centre, reach ~1 m from the shoulder.
     Position servos (kp 2000 / 400 N m/rad, critically damped), gravity compensation on every link.
     The fingertip sphere is spring-loaded along the stylus (joint tip_slide, 300 N/m).
     `arm_base` is placed at assembly (sim/scene.py), 0.5 m from the object, facing it along +x.
     The fingertip radius is set at assembly (default 5 mm); tip_site is at the sphere's centre with
     its z axis along the stylus (the approach direction). -->
<mujoco model="tactile-glances-arm">
  <include file="table.xml"/>
  <default>
    <default class="arm">
      <joint armature="0.1" damping="5"/>
      <position kp="2000" dampratio="1" forcerange="-150 150"/>
      <default class="wrist">
        <joint armature="0.02" damping="1"/>
        <position kp="400" dampratio="1" forcerange="-28 28"/>
      </default>
    </default>
  </default>
  <worldbody>
    <body name="arm_base" pos="-0.5 0 0">
      <geom name="pedestal" class="robot" type="cylinder" fromto="0 0 0 0 0 0.1" size="0.07" mass="5"/>
      <body name="link1" pos="0 0 0.1" gravcomp="1">
        <joint name="j1" class="arm" axis="0 0 1" range="-2.97 2.97"/>
        <geom name="link1" class="robot" type="cylinder" fromto="0 0 0 0 0 0.06" size="0.06" mass="3"/>
        <body name="link2" pos="0 0 0.06" gravcomp="1">
          <joint name="j2" class="arm" axis="0 1 0" range="-2.1 2.1"/>
          <geom name="link2" class="robot" type="capsule" fromto="0 0 0 0 0 0.42" size="0.045" mass="4"/>
          <body name="link3" pos="0 0 0.42" gravcomp="1">
            <joint name="j3" class="arm" axis="0 1 0" range="-2.8 2.8"/>
            <geom name="link3" class="robot" type="capsule" fromto="0 0 0 0 0 0.36" size="0.035" mass="2"/>
            <body name="link4" pos="0 0 0.39" gravcomp="1">
              <joint name="j4" class="wrist" axis="0 0 1" range="-3.1 3.1"/>
              <geom name="link4" class="robot" type="sphere" size="0.028" mass="0.6"/>
              <body name="link5" gravcomp="1">
                <joint name="j5" class="wrist" axis="0 1 0" range="-2.6 2.6"/>
                <inertial pos="0 0 0" mass="0.3" diaginertia="3e-4 3e-4 3e-4"/>
                <body name="link6" gravcomp="1">
                  <joint name="j6" class="wrist" axis="0 0 1" range="-3.1 3.1"/>
                  <geom name="link6" class="robot" type="capsule" fromto="0 0 0.035 0 0 0.065" size="0.028" mass="0.4"/>
                  <geom name="flange" class="robot" type="cylinder" fromto="0 0 0.065 0 0 0.075" size="0.02" mass="0.1"/>
                  <!-- stylus ends inside the fingertip sphere; its radius/length are reset at assembly -->
                  <geom name="stylus" class="robot" type="capsule" fromto="0 0 0.075 0 0 0.165" size="0.003" mass="0.02" rgba="0.3 0.3 0.3 1"/>
                  <!-- spring-loaded fingertip (like a touch-trigger probe): the sphere slides back along
                       the stylus against a 300 N/m spring, so the arm's inertia does not hammer the object;
                       0.5 N deflects it ~1.7 mm. Passive joint, not used by the IK. -->
                  <body name="fingertip" pos="0 0 0.17" gravcomp="1">
                    <joint name="tip_slide" type="slide" axis="0 0 1" stiffness="300" damping="2.5"
                           armature="0.001" range="-0.006 0.002" springref="0"/>
                    <geom name="tip" class="robot" type="sphere" size="0.005" mass="0.005" rgba="0.9 0.2 0.2 1"/>
                    <site name="tip_site" type="sphere" size="0.0055" rgba="1 0 0 0"/>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <position name="a1" class="arm" joint="j1" ctrlrange="-2.97 2.97"/>
    <position name="a2" class="arm" joint="j2" ctrlrange="-2.1 2.1"/>
    <position name="a3" class="arm" joint="j3" ctrlrange="-2.8 2.8"/>
    <position name="a4" class="wrist" joint="j4" ctrlrange="-3.1 3.1"/>
    <position name="a5" class="wrist" joint="j5" ctrlrange="-2.6 2.6"/>
    <position name="a6" class="wrist" joint="j6" ctrlrange="-3.1 3.1"/>
  </actuator>
  <sensor>
    <touch name="tip_touch" site="tip_site"/>
  </sensor>
</mujoco>
