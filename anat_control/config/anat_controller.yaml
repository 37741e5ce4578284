# The hierarchical controller (anat_controller); gains are the paper's.
# Defaults of every parameter; `ros2 run ... --ros-args --params-file` this file
# (or a copy) to change them. Values marked read-only take effect at start-up.
# Generated from the node's spec by `make params`; do not edit by hand.
/**/anat_controller:
  ros__parameters:
    # robot model; '' = the URDF shipped in anat_description (read-only)
    urdf_path: ""
    # joints held fixed (read-only)
    locked_joints: ["joint6", "joint7"]
    # their values [rad or m] (read-only)
    locked_positions: [0.0, 0.0]
    # torque law, one of ['computed_torque', 'hierarchical', 'pd_gravity'] (read-only)
    controller: "hierarchical"
    # Kp_i of eq. (19) [1/s^2], joint 1 first; each > 0
    kp: [80.0, 35.0, 25.0, 25.0, 20.0]
    # Kd_i of eq. (19) [1/s], joint 1 first; each > 0
    kd: [80.0, 1.85, 2.0, 12.0, 12.0]
    # control rate [Hz]: the timer of trigger timer, the expected rate of trigger state (read-only)
    rate: 1000.0
    # 'realtime' (wall clock) or 'lockstep' (answers each state at its stamp) (read-only)
    mode: "realtime"
    # realtime: 'state' (command on each joint_states) or 'timer' (a timer at rate, newest joint_states) (read-only)
    trigger: "state"
    # age beyond the newest reference point after which the controller holds [s]
    reference_timeout: 0.05
    # realtime: no command once the newest joint_states arrived longer ago [s], on this node's clock; at least two periods
    state_timeout: 0.05
    # realtime: a joint_states that waited in the queue longer than this [s] (its arrival - stamp above the floor of the last 2 s) is skipped, not answered: the drive refuses late answers (the mock plant's max_command_latency), so a controller that fell behind answers the newest state, not the queue (read-only)
    max_state_lag: 0.01
    # refuse a joint_states whose stamp is further than this from its arrival [s] (read-only)
    stamp_tolerance: 0.5
    # frame of tool_position (read-only)
    frame_id: "base_link"
    # the safe state (no fresh reference, emergency stop) stops the robot and ramps from the last command to the full hold over at least this time [s] (longer from a fast motion or a large offset, so each step stays within max_torque_step) (read-only)
    safe_ramp: 0.05
    # shortest blend from the measured state onto the reference on re-entry into tracking [s]; longer when the offset needs it (its speed stays within half the velocity limit) (read-only)
    blend_time: 0.5
    # enter and re-enter tracking through the blend from the measured state (false: the law meets the whole error at once, the paper's raw law; not for hardware: a start off the reference steps the torque) (read-only)
    resume_blend: true
    # the safe hold's PD bandwidth w [rad/s]: Kp = m w^2, Kd = 2 zeta m w, m the inertia each joint feels; plus gravity (read-only)
    hold_bandwidth: 50.0
    # the safe hold's PD damping ratio zeta (read-only)
    hold_damping_ratio: 1.0
    # largest change of the command per control period, as a fraction of each joint's effort limit (5 N on joint 1): from one command to the next, times the periods between them (at most 4) (read-only)
    max_torque_step: 0.02
    # bound each command within max_torque_step of the torque acting (false: unbounded steps; not for hardware) (read-only)
    torque_step_limit: true
    # bound the command by the soft joint-position limits and the URDF velocity limits (ros_control's soft-limit law, on the joint accelerations the command causes; false: not for hardware) (read-only)
    soft_limits: true
    # the soft limits lie this fraction of each joint's range inside the URDF limits (read-only)
    soft_limit_margin: 0.02
    # k_p of the soft-limit law: allowed speed per distance left to a soft limit [1/s] (read-only)
    soft_limit_k_position: 20.0
    # k_v of the soft-limit law: allowed joint acceleration per velocity beyond the bound [1/s] (read-only)
    soft_limit_k_velocity: 50.0
    # FollowJointTrajectory: default path tolerance of every joint [m or rad]; 0 = not checked (read-only)
    path_position_tolerance: 0.0
    # FollowJointTrajectory: default goal tolerance of every joint [m or rad]; 0 = not checked (read-only)
    goal_position_tolerance: 0.0
    # FollowJointTrajectory: the goal is reached once every joint is slower than this [m/s or rad/s]; 0 = not checked (read-only)
    stopped_velocity_tolerance: 0.01
    # FollowJointTrajectory: abort a goal not within its goal tolerance this long after its last point [s]; 0 = no limit (read-only)
    goal_time_tolerance: 0.0
