"""Robot motion: NEXTAGE kinematics, IK, ruckig time-parameterisation, pick plans."""
