"""ANAT bringup: the graph defined once, the process that composes nodes, the launch file."""
