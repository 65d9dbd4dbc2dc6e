"""The Unitree G1 (29 dof) humanoid: its MuJoCo and Pinocchio models, built at run time from
the URDF and meshes of the installed ``example-robot-data`` package (the ``g1`` extra).

One source of truth, the URDF: :mod:`common.g1.source` finds and reads it,
:mod:`common.g1.mujoco_model` compiles the simulator's model from it (free pelvis, box feet,
armature, force-limited position servos, sensors), :mod:`common.g1.pinocchio_model` builds
the controllers' model from the same file, and :mod:`common.g1.posture` maps configurations
between the two (joints by name; MuJoCo quaternions are w x y z, Pinocchio's x y z w).
"""
