"""Workspace trajectories for the ANAT: the paper's rectangle."""

from anat_trajectory.rectangle import Rectangle, RectangleConfig, WorkspaceSample

__all__ = ['Rectangle', 'RectangleConfig', 'WorkspaceSample']
