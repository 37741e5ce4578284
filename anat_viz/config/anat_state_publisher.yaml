# The robot state publisher (anat_state_publisher): robot_description, /tf, /tf_static.
# Defaults of every parameter; `ros2 run ... --ros-args --params-file` this file
# (or a copy) to change them. Values marked read-only take effect at start-up.
# Generated from the node's spec by `make params`; do not edit by hand.
/**/anat_state_publisher:
  ros__parameters:
    # the URDF text; '' = the URDF shipped in anat_description; a new one is published with its fixed transforms
    robot_description: ""
    # the most /tf updates per second of joint_states stamps [Hz]
    publish_frequency: 20.0
    # send /tf for every joint_states, whatever its stamp
    ignore_timestamp: false
    # prepended to every frame name (e.g. 'robot1/')
    frame_prefix: ""
