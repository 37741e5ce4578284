# The simulated ANAT (anat_mock_plant).
# Defaults of every parameter; `ros2 run ... --ros-args --params-file` this file
# (or a copy) to change them. Values marked read-only take effect at start-up.
# Generated from the node's spec by `make params`; do not edit by hand.
/**/anat_mock_plant:
  ros__parameters:
    # robot model; '' = the URDF shipped in anat_description (read-only)
    urdf_path: ""
    # joints held fixed (read-only)
    locked_joints: ["joint6", "joint7"]
    # their values [rad or m] (read-only)
    locked_positions: [0.0, 0.0]
    # simulation and joint_states rate [Hz] (read-only)
    rate: 1000.0
    # 'realtime' (wall clock) or 'lockstep' (publishes /clock) (read-only)
    mode: "realtime"
    # start configuration per active joint [m, rad]; [0.0] = mid-range (read-only)
    initial_positions: [0.0]
    # plant masses/inertias vs the model (read-only)
    mass_scale: 1.0
    # plant friction vs the model (read-only)
    friction_scale: 1.0
    # longest RK4 sub-step [s] (read-only)
    max_step: 0.0005
    # per active joint [m or rad per count]; [0.0] = ideal (read-only)
    encoder_resolution: [0.0]
    # position noise std [m or rad] (read-only)
    position_noise: 0.0
    # velocity noise std [m/s or rad/s] (read-only)
    velocity_noise: 0.0
    # seed of the measurement noise (read-only)
    seed: 0
    # extra transport delay: a command acts this many periods after the one it answers (0: the next period) (read-only)
    command_delay: 0
    # realtime: engage on_command_loss when the newest command arrived longer ago [s], on this node's clock; at least two periods (read-only)
    command_timeout: 0.1
    # realtime: refuse a command whose stamp is further than this from its arrival [s] (read-only)
    stamp_tolerance: 0.5
    # realtime: refuse a command answering a state this node sent longer ago than this [s] (the loop's delay, on this node's clock: a stall's answers; a loop delayed by about 20 ms leaves the paper's joint-1 gains no phase margin); at least two periods (read-only)
    max_command_latency: 0.02
    # realtime: the drive's reaction while no fresh command arrives: 'hold' (PD at the last measured position + gravity), 'brake' (ideal brake: the state frozen) or 'zero' (zero torque: joint 1 falls) (read-only)
    on_command_loss: "hold"
    # the 'hold' reaction's PD bandwidth w [rad/s]: Kp = m w^2, Kd = 2 zeta m w, m the inertia each joint feels; plus gravity (read-only)
    hold_bandwidth: 50.0
    # the 'hold' reaction's PD damping ratio zeta (read-only)
    hold_damping_ratio: 1.0
    # lockstep: report a wait for a command longer than this [s, wall] (read-only)
    lockstep_timeout: 2.0
