"""The robot: the ARMAR-III style URDF, Pinocchio kinematics (the only module that imports
Pinocchio), the Soechting–Flanders arm parameters and the simulated joint motion."""
