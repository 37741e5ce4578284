# The microcontroller link (anat_serial_bridge).
# Defaults of every parameter; `ros2 run ... --ros-args --params-file` this file
# (or a copy) to change them. Values marked read-only take effect at start-up.
# Generated from the node's spec by `make params`; do not edit by hand.
/**/anat_serial_bridge:
  ros__parameters:
    # robot model; '' = the URDF shipped in anat_description (read-only)
    urdf_path: ""
    # joints held fixed (read-only)
    locked_joints: ["joint6", "joint7"]
    # their values [rad or m] (read-only)
    locked_positions: [0.0, 0.0]
    # serial device or pyserial URL (the emulator prints its pty) (read-only)
    port: "/dev/ttyUSB0"
    # UART rate [bit/s] (read-only)
    baud_rate: 1000000
    # longest wait of one serial read [s] (read-only)
    read_timeout: 0.002
    # YAML of joints: [{name, direction, offset, counts_per_unit, torque_per_amp}]; '' = the model's joints in order, the emulator's drives (read-only)
    calibration_file: ""
    # 'realtime' (states stamped on arrival) or 'lockstep' (the MCU's tick is the time: publishes /clock) (read-only)
    mode: "realtime"
    # configure and activate on start (retrying until the port answers); false: wait for the lifecycle transitions (read-only)
    autostart: true
    # wait for IDENT after HELLO [s] (read-only)
    handshake_timeout: 1.0
    # send the safe output (torque disabled: the drive holds) when the newest effort_command arrived longer ago [s], on this node's clock (read-only)
    command_timeout: 0.05
    # report the link silent when no STATE frame came for this long [s] (read-only)
    state_timeout: 0.05
    # realtime: refuse an effort_command stamped further than this from its arrival [s] (read-only)
    stamp_tolerance: 0.5
    # realtime: refuse an effort_command answering a joint_states this node published longer ago than this [s] (computed from where the robot was) (read-only)
    max_command_latency: 0.02
    # realtime: a STATE frame that waited in the port buffer longer than this [s] (its MCU tick's lag behind its arrival above the floor of the last 2 s) is counted as stale_states and not published: its answer would come too late for max_command_latency (read-only)
    max_state_lag: 0.01
    # retry a lost or absent port this often [s] (read-only)
    reconnect_period: 0.5
    # lockstep: publish the last joint_states again, and keep the link alive, after this long without a command [s, wall] (read-only)
    lockstep_poll: 0.05
