"""The ANAT seen by the ROS world: robot_description and tf (as robot_state_publisher), markers."""
