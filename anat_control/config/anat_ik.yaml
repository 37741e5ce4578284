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
    # integrate no workspace_reference before a workspace_plan covering it was checked against the limits; false: a stream without a plan runs unchecked (with a warning) (read-only)
    require_plan: true
    # the plan's joint velocities, accelerations and torques must stay within this fraction of their limits (read-only)
    plan_headroom: 0.9
    # the plan's joint positions must stay this fraction of each range inside the URDF limits (read-only)
    plan_position_margin: 0.02
    # largest IK task error along the plan [m] (read-only)
    plan_task_tolerance: 0.001
    # a workspace_reference point further than this from the checked plan stops the IK [m] (read-only)
    plan_match_tolerance: 0.001
    # joint acceleration limits of the plan check [m/s^2, rad/s^2], one per active joint; [0.0] = the assumed ones of anat_description (5 m/s^2 prismatic, 30 rad/s^2 revolute) (read-only)
    plan_acceleration_limits: [0.0]
