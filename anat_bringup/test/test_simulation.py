"""The offline closed loop reproduces the experiment's tracking (no ROS)."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from anat_bringup.metrics import PAPER_MAX_JOINT_ERROR
from anat_bringup.simulation import SimulationConfig, main, run_offline
from anat_description.model import AnatModel, load_model
from anat_hw_bridge.plant import PlantConfig


@pytest.fixture(scope='module')
def anat() -> AnatModel:
    """The experiment's model: joints 6 and 7 locked at 0, five active joints."""
    return load_model()


@pytest.fixture(scope='module')
def nominal(anat):
    """One lap of the default rectangle (after a 1 s hold), the plant equal to the model."""
    return run_offline(anat)


def test_nominal_model_tracks_to_1e3(nominal):
    """With the nominal model every joint stays within 1e-3 (rad; m for joint 1)."""
    metrics, _ = nominal
    assert max(metrics.max_abs_joint_error_rad) < 1e-3
    assert metrics.max_workspace_error_m < 1e-3


def test_heavier_plant_stays_within_the_papers_bound(anat):
    """With the plant's masses +20 % the joint errors stay below the paper's 0.075."""
    config = SimulationConfig(plant=PlantConfig(mass_scale=1.2))
    metrics, _ = run_offline(anat, config)
    assert max(metrics.max_abs_joint_error_rad) < PAPER_MAX_JOINT_ERROR
    # The gravity error the low Kp_1 leaves: about 0.2 g / Kp_1 on joint 1.
    assert metrics.max_abs_joint_error_rad[0] == pytest.approx(0.2 * 9.81 / 80.0, rel=0.1)


def test_trace_is_the_whole_lap(nominal):
    """The trace covers the hold and the lap tick by tick and ends at the start corner."""
    metrics, trace = nominal
    assert trace.t[0] == 0.0 and trace.t[-1] == pytest.approx(metrics.duration_s)
    assert metrics.duration_s == pytest.approx(9.0)
    assert np.all(trace.x_d[:1001] == trace.x_d[0])  # the hold at the start corner
    np.testing.assert_allclose(np.diff(trace.t), 1e-3)
    np.testing.assert_allclose(trace.x_d[-1], trace.x_d[0], atol=1e-12)
    np.testing.assert_allclose(trace.x[-1], trace.x_d[-1], atol=1e-3)
    assert np.max(trace.task_error) < 1e-4


def test_run_is_deterministic(anat, nominal):
    """Two runs with the same configuration give identical metrics."""
    again, _ = run_offline(anat)
    assert again == nominal[0]


def test_noise_and_quantization_still_track(anat):
    """A 4096-count encoder and velocity noise keep the errors within the paper's bound."""
    base = SimulationConfig()
    plant = PlantConfig(encoder_resolution=(1e-5,) + (2 * np.pi / 4096,) * 4,
                        velocity_noise=1e-3)
    metrics, _ = run_offline(anat, replace(base, plant=plant))
    assert max(metrics.max_abs_joint_error_rad) < PAPER_MAX_JOINT_ERROR


def test_command_prints_table_and_writes_metrics(tmp_path, capsys):
    """anat_offline_sim prints the per-joint table and writes the metrics keys."""
    out = tmp_path / 'metrics.json'
    assert main(['--rate', '500', '--json', str(out)]) == 0
    printed = capsys.readouterr().out
    assert 'joint5' in printed and '0.075' in printed and 'workspace error' in printed
    data = json.loads(out.read_text())
    assert set(data) >= {'joints', 'max_abs_joint_error_rad', 'rms_joint_error_rad',
                         'max_workspace_error_m', 'rms_workspace_error_m', 'laps', 'mode',
                         'controller', 'control_rate_hz', 'duration_s'}
    assert data['control_rate_hz'] == 500.0 and data['mode'] == 'offline'
    assert len(data['max_abs_joint_error_rad']) == 5


def test_command_refuses_bad_input(capsys):
    """A bad option value exits non-zero with the field's name, not a traceback."""
    assert main(['--mass-scale', '-1']) == 2
    assert 'mass_scale = -1.0 must be within [0.01, 100]' in capsys.readouterr().err


def test_command_takes_the_experiments_parameter_file(capsys):
    """--params: the shipped mismatch-and-sensors scenario, measured and true figures."""
    scenario = Path(__file__).resolve().parents[1] / 'config' / 'mismatch_and_sensors.yaml'
    assert main(['--params', str(scenario), '--rate', '250']) == 0
    printed = capsys.readouterr().out
    assert '250 Hz' in printed and 'true state: max |e|' in printed


def test_sensor_effects_separate_measured_and_true_errors(anat):
    """With quantization and noise, measured and true errors differ; without, they agree."""
    plant = PlantConfig(encoder_resolution=(1e-4,) * 5, position_noise=1e-5)
    noisy, _ = run_offline(anat, SimulationConfig(plant=plant, seed=3))
    assert noisy.max_abs_joint_error_rad != noisy.max_abs_joint_error_true_rad
    assert max(noisy.max_abs_joint_error_rad) > 4e-5  # at least the quantization step / 2
    clean, _ = run_offline(anat)
    assert clean.max_abs_joint_error_rad == clean.max_abs_joint_error_true_rad
