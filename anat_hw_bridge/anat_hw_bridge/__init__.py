"""Hardware side of the ANAT: the simulated plant, and later the microcontroller link."""
