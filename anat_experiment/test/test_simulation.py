"""The offline closed loop reproduces the experiment's tracking (no ROS)."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from anat_description.model import AnatModel
from anat_experiment.metrics import PAPER_MAX_JOINT_ERROR
from anat_experiment.simulation import SimulationConfig, main, run_offline
from anat_hw_bridge.plant import PlantConfig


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
    scenario = (Path(__file__).resolve().parents[2] / 'anat_bringup' / 'config'
                / 'mismatch_and_sensors.yaml')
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


def eq20_error(t: np.ndarray, e0: float, kp: float, kd: float) -> np.ndarray:
    """The solution of eq. (20), e'' + Kd e' + Kp e = 0, from e(0) = e0 at rest [m]."""
    root = np.sqrt(complex(kd * kd - 4.0 * kp))
    s1, s2 = (-kd + root) / 2.0, (-kd - root) / 2.0
    if abs(s1 - s2) < 1e-9:  # critically damped: (e0 + (-s1) e0 t) e^(s1 t)
        return (e0 * (1.0 - s1.real * t) * np.exp(s1.real * t))
    a, b = e0 * s2 / (s2 - s1), -e0 * s1 / (s2 - s1)  # e(0) = e0, e'(0) = 0
    return (a * np.exp(s1 * t) + b * np.exp(s2 * t)).real


def offset_start(anat: AnatModel, offset: float, config: SimulationConfig) -> SimulationConfig:
    """``config`` with the plant starting ``offset`` [m] off joint 1's start reference."""
    from anat_control.ik import ClikIntegrator
    from anat_trajectory.rectangle import Rectangle

    start = Rectangle(config.rectangle).sample(0.0)
    q = ClikIntegrator(anat, config.ik).start(start.x, start.x_dot, start.x_ddot).q
    q[0] += offset
    return replace(config, q_start=tuple(q.tolist()))


RAW = {'resume_blend': False, 'step_limit': False}


@pytest.mark.parametrize('kp, kd', [(80.0, 80.0), (100.0, 20.0), (400.0, 16.0)])
def test_the_raw_law_decays_an_offset_as_eq20(anat, kp, kd):
    """Protective stages off: joint 1 started 0.02 m off its reference obeys eq. (20).

    Joint 1, the carriage, is dynamically decoupled from the modules on its axis, so its
    error alone is eq. (20)'s. Over the start hold (the reference at rest) the RMS of
    the error is that of the solution within 1 %.
    """
    from anat_control.hierarchical import HierarchicalConfig
    from anat_control.soft_limits import SoftLimitConfig
    from anat_trajectory.rectangle import RectangleConfig

    paper = HierarchicalConfig()
    gains = HierarchicalConfig((kp, *paper.kp[1:]), (kd, *paper.kd[1:]))
    config = SimulationConfig(gains=gains, soft_limits=SoftLimitConfig(enabled=False),
                              rectangle=RectangleConfig(t_start=2.0), **RAW)
    _, trace = run_offline(anat, offset_start(anat, 0.02, config))
    hold = trace.t <= 2.0
    e = (trace.q_d - trace.q)[hold, 0]
    expected = eq20_error(trace.t[hold], e[0], kp, kd)
    assert e[0] == pytest.approx(-0.02, abs=1e-9)
    rms, rms_expected = np.sqrt(np.mean(e ** 2)), np.sqrt(np.mean(expected ** 2))
    print(f'Kp {kp:g}, Kd {kd:g}: RMS {rms:.6e} m, eq. (20) {rms_expected:.6e} m')
    assert rms == pytest.approx(rms_expected, rel=0.01)


def test_with_the_blend_the_start_is_not_eq20(anat):
    """The resume blend (on by default) reshapes the same start: far from eq. (20)."""
    from anat_control.soft_limits import SoftLimitConfig
    from anat_trajectory.rectangle import RectangleConfig

    config = SimulationConfig(soft_limits=SoftLimitConfig(enabled=False),
                              rectangle=RectangleConfig(t_start=2.0), step_limit=False)
    _, trace = run_offline(anat, offset_start(anat, 0.02, config))
    hold = trace.t <= 2.0
    e = (trace.q_d - trace.q)[hold, 0]
    expected = eq20_error(trace.t[hold], e[0], 80.0, 80.0)
    print(f'blend on: RMS {np.sqrt(np.mean(e ** 2)):.6e} m, eq. (20) '
          f'{np.sqrt(np.mean(expected ** 2)):.6e} m')
    assert abs(np.sqrt(np.mean(e ** 2)) / np.sqrt(np.mean(expected ** 2)) - 1.0) > 0.1
