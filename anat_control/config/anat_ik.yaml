# The pseudo-inverse IK node (anat_ik), eq. (3).
# Defaults of every parameter; `ros2 run ... --ros-args --params-file` this file
# (or a copy) to change them. Values marked read-only take effect at start-up.
# Generated from the node's spec by `make params`; do not edit by hand.
/**/anat_ik:
  ros__parameters:
    # robot model; '' = the URDF shipped in anat_description (read-only)
    urdf_path: ""
    # joints held fixed (read-only)
    locked_joints: ["joint6", "joint7"]
    # their values [rad or m] (read-only)
    locked_positions: [0.0, 0.0]
    # task position gain [1/s^2]
    kp: 400.0
    # task velocity gain [1/s]
    kd: 40.0
    # self-motion damping [1/s]
    null_damping: 10.0
    # pull to the start posture [1/s^2]
    null_posture: 4.0
    # DLS starts below this singular value [m]
    sigma_threshold: 0.02
    # DLS damping at a singular value of 0 [m]
    damping_max: 0.02
    # W diagonal, one per active joint; [0.0] = none
    joint_weights: [0.0]
    # longest integration step [s]; longer gaps between points are sub-stepped
    max_step: 0.01
