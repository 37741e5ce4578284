"""ANAT benchmark: the cores, the middleware, the real-time loop and the link, timed."""
