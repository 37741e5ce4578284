"""The experiment through the C firmware under simavr.

controller -> bridge -> pty -> hub ATmega16 -> SPI -> five joint ATmega16s -> PWM ->
motors -> encoders -> back.
"""

from __future__ import annotations

import numpy as np

from anat_hw_bridge.firmware_sim import harness_figures

from ros_helpers import experiment, new_domain_id


def test_lockstep_through_the_firmware_tracks_the_rectangle(tmp_path):
    """``anat_experiment --plant firmware``, lockstep, the default rectangle, recorded.

    Within the paper's 0.075 rad on every joint (measured: 0.041 rad on joint 5, 4.6e-4 m
    on joint 1; the emulator's realistic chain: 0.039 rad and 4.0e-5 m: the firmware
    applies a command two ticks after the state it answers, where the emulator in
    lockstep applies it at once). Every tick came; at every physics step of the run the
    firmware's encoder count is the plant's; the harness replayed every edge; the bag and
    the figures are there as with the other plants. (The firmware and its harness repeat
    a run byte for byte under a scripted host, test/test_firmware.py; through the whole
    graph two runs still differ, from 2.5 s on, by 1e-7 rad in the RMS: not yet found.)
    """
    run, metrics = experiment(tmp_path, new_domain_id(), '--mode', 'lockstep', '--plant',
                              'firmware', bag=True, timeout=600.0)
    assert run.returncode == 0, run.stdout + run.stderr
    assert metrics['plant'] == 'firmware' and metrics['control_rate_hz'] == 1000.0
    assert max(metrics['max_abs_joint_error_rad']) < 0.075, metrics
    assert metrics['ticks'] == metrics['expected_ticks']
    rows = np.loadtxt(tmp_path / 'firmware_trace.csv', delimiter=',')
    cols = rows[:, 1:].reshape(len(rows), -1, 8)
    assert np.array_equal(cols[:, :, 0], cols[:, :, 1])  # firmware count == replayed
    assert np.array_equal(cols[1:, :, 1], cols[:-1, :, 2])  # replayed == plant's
    figures = harness_figures((tmp_path / 'logs' / 'anat_firmware_sim.log').read_text())
    assert sum(figures['encoder_overruns']) == 0, figures
    assert (tmp_path / 'bag' / 'metadata.yaml').exists() and (tmp_path / 'report.md').exists()
