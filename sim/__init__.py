"""tactile-glances sim: the MuJoCo side (coacd decomposition, scene, arm + mink IK, physical probe).

The only package that imports mujoco or mink.
"""
