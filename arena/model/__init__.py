"""Pure models without I/O: geometry, kinematics, the EKF, markers and value types."""
