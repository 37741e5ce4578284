"""ANAT control: pseudo-inverse IK, the hierarchical torque law, and the closed loop."""
