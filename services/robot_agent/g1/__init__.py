"""The G1's on-board walking controller, free of the bus (it runs in the robot agent's
process; tests and tools call it directly).

Per control tick: a footstep plan and its ZMP reference (:mod:`.walk_plan`), the CoM from a
Kajita ZMP preview over it (:mod:`.preview`), a whole-body IK with pink for the feet, the
CoM, the pelvis and torso orientation and a posture (:mod:`.whole_body_ik`), position targets
plus an inverse-dynamics feed-forward (:mod:`.feedforward`), the base state from leg
kinematics and the IMU (:mod:`.estimator`) and a DCM / ankle-CoP stabilizer on the measured
CoP (:mod:`.stabilizer`); :mod:`.controller` puts them together.

Status (research, not yet meeting its test reliably): see docs/g1.md.
"""
