# The rectangle trajectory publisher (anat_rectangle_trajectory).
# Defaults of every parameter; `ros2 run ... --ros-args --params-file` this file
# (or a copy) to change them. Values marked read-only take effect at start-up.
# Generated from the node's spec by `make params`; do not edit by hand.
/**/anat_rectangle_trajectory:
  ros__parameters:
    # robot model; '' = the URDF shipped in anat_description (read-only)
    urdf_path: ""
    # joints held fixed (read-only)
    locked_joints: ["joint6", "joint7"]
    # their values [rad or m] (read-only)
    locked_positions: [0.0, 0.0]
    # rectangle center [m], base frame (read-only)
    center: [0.4, 0.05, 0.25]
    # first in-plane direction (width) (read-only)
    u: [0.0, 1.0, 0.0]
    # second in-plane direction (height) (read-only)
    v: [1.0, 0.0, 1.0]
    # size along u [m] (read-only)
    width: 0.16
    # size along v [m] (read-only)
    height: 0.12
    # time of one lap [s] (read-only)
    lap_duration: 8.0
    # number of laps (read-only)
    laps: 1
    # 0..3: (-u,-v), (+u,-v), (+u,+v), (-u,+v) (read-only)
    start_corner: 0
    # hold at the start corner before moving [s] (read-only)
    start_delay: 1.0
    # points per second of the reference stream [Hz] (read-only)
    rate: 1000.0
    # how far ahead of the clock points are published [s] (read-only)
    lookahead: 0.5
    # messages per second (wall clock) [Hz] (read-only)
    publish_rate: 100.0
    # points per second of the whole motion published latched on workspace_plan before it starts, for the check before motion [Hz] (read-only)
    plan_rate: 100.0
    # frame of the points (read-only)
    frame_id: "base_link"
    # start the timeline once this many subscribers are matched on workspace_reference (read-only)
    wait_for_subscribers: 1
    # refuse a rectangle the model cannot reach (read-only)
    check_reach: true
