# The planned path and the measured tool trace as markers (anat_markers).
# Defaults of every parameter; `ros2 run ... --ros-args --params-file` this file
# (or a copy) to change them. Values marked read-only take effect at start-up.
# Generated from the node's spec by `make params`; do not edit by hand.
/**/anat_markers:
  ros__parameters:
    # MarkerArray messages per second while something changed [Hz] (read-only)
    publish_rate: 10.0
    # the last seconds of tool_position stamps the trace shows [s]; 0 = the whole run
    trace_duration: 10.0
    # the least spacing of the trace points stamps [s]
    trace_period: 0.01
    # width of the path and the trace [m]
    line_width: 0.003
    # diameter of the sphere at the tool point [m]
    tool_diameter: 0.015
