"""The serial bridge on real DDS and a real pty: controller -> bridge -> emulator -> bridge.

Separate processes (the emulator is a chip of its own), localhost-only DDS, every
process stopped by its pid when the test ends, passed or failed.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import time
from concurrent.futures import ThreadPoolExecutor
from contextlib import ExitStack
from pathlib import Path

import numpy as np
import yaml

from ros_helpers import (
    HERE,
    assert_efforts_safe,
    experiment,
    joint1_after,
    kill,
    margin,
    new_domain_id,
    node_args,
    probe,
    samples,
    started,
    status_since,
    wait_for,
    wait_probe_ready,
    wait_samples,
    wait_watched_past,
)

BRIDGE = 'anat_serial_bridge'
#: The golden metrics of the lockstep runs (test_ros_graph).
DATA = HERE / 'data'
#: [Hz] the emulated MCU's rate in the rig's tests: an emulator, a bridge, a controller
#: and a probe in processes. What they check holds at any speed of the host.
RATE = 250.0


def params_file(tmp_path: Path, link: Path, rate: float) -> Path:
    """The bridge on ``link``; the controller at the MCU's rate, on arrival of states."""
    path = tmp_path / 'params.yaml'
    path.write_text(yaml.safe_dump({
        '/**/anat_serial_bridge': {'ros__parameters': {'port': str(link),
                                                       'reconnect_period': 0.2}},
        '/**/anat_controller': {'ros__parameters': {'rate': rate}}}))
    return path


def emulator_args(link: Path, rate: float) -> list[str]:
    """The emulator in real time at ``rate`` on a pty linked at ``link``."""
    return ['-m', 'anat_hw_bridge.mcu_emulator', '--link', str(link), '--period-us',
            str(round(1e6 / rate))]


def wait_link(link: Path, timeout: float = 30.0) -> None:
    """Until the emulator's pty is linked at ``link``."""
    wait_for(link.exists, timeout, f'the emulator to link {link}')


def states_between(path: Path, since: float, until: float) -> int:
    """How many joint_states the probe received between the two monotonic times."""
    return len(joint1_after(path, since, until))


def joint1_over(path: Path, since: float, seconds: float, rate: float, what: str
                ) -> list[float]:
    """Joint 1 [m] in the first ``seconds`` x ``rate`` states received after ``since``."""
    return [s['q'][0] for s in wait_samples(path, since, int(seconds * rate), what)]


def states_stopped(path: Path, since: float, seconds: float, what: str) -> int:
    """The states received in ``seconds`` after ``since``, once the probe watched past it."""
    wait_watched_past(path, since + seconds, what)
    return states_between(path, since, since + seconds)


class Link:
    """The follow probe, the emulator on a pty and what a test starts beside them.

    Every process is entered on ``stack``: stopped by its pid when the test ends.
    """

    def __init__(self, stack: ExitStack, tmp_path: Path) -> None:
        """The probe (on joint_states), then the emulator; its pty is linked."""
        self.stack, self.tmp_path = stack, tmp_path
        self.domain = new_domain_id()
        self.rate = RATE
        self.link = tmp_path / 'mcu'
        self.params = params_file(tmp_path, self.link, self.rate)
        self.follow = tmp_path / 'follow.jsonl'
        stack.enter_context(started([str(HERE / 'ros_probe.py'), 'follow', str(self.follow),
                                     'joint_states'], self.domain, tmp_path / 'probe.log'))
        wait_probe_ready(self.follow)
        self.emulator = self.start_emulator('emulator_0')

    def start_emulator(self, log: str) -> subprocess.Popen:
        """An emulator on the link (again); returns once its pty is linked."""
        proc = self.stack.enter_context(started(emulator_args(self.link, self.rate),
                                                self.domain,
                                                self.tmp_path / f'{log}.log'))
        wait_link(self.link)
        return proc

    def start_node(self, module: str, log: str, *params: str) -> subprocess.Popen:
        """``module`` with the test's parameter file (and ``params``: -p name:=value)."""
        extra = [arg for p in params for arg in ('-p', p)]
        return self.stack.enter_context(started(node_args(
            module, '--params-file', str(self.params), *extra), self.domain,
            self.tmp_path / f'{log}.log'))

    def start_bridge(self, *params: str) -> subprocess.Popen:
        """The bridge node; its log is bridge.log."""
        return self.start_node('anat_hw_bridge.serial_bridge_node', 'bridge', *params)

    def start_controller(self, log: str) -> subprocess.Popen:
        """A controller (with no reference: its safe hold)."""
        return self.start_node('anat_control.controller_node', log)

    def bridge_log(self) -> str:
        """What the bridge logged so far."""
        return (self.tmp_path / 'bridge.log').read_text()

    def enabled_since(self, since: float) -> bool:
        """Whether the bridge reported its link up with torque enabled, only, since then."""
        return (status_since(self.follow, BRIDGE, since, 'link up')
                and not status_since(self.follow, BRIDGE, since, 'torque disabled'))

    def wait_enabled(self, timeout: float = 60.0) -> None:
        """Until the bridge's last reports say torque enabled."""
        wait_for(lambda: self.enabled_since(time.monotonic() - 1.5), timeout, 'torque enabled')


def test_bridge_closes_the_loop_and_survives_losing_the_controller_and_the_port(tmp_path, host):
    """The controller's safe hold through the link; a killed controller; a lost pty.

    - The controller (no reference: its safe hold, gravity + PD) commands the emulated
      MCU through the bridge: the bridge reports the link up with torque enabled, and
      joint 1 (63 N of weight) stays within 1 mm.
    - kill -9 the controller: the bridge sends the safe output and says so; the MCU's
      drive holds joint 1 within 1 mm.
    - kill -9 the emulator: the bridge reports the lost port as an ERROR, and
      joint_states stops. A new emulator on the same path: the bridge reopens it,
      handshakes and drives it again once a fresh command arrives.
    """
    with ExitStack() as stack:
        rig = Link(stack, tmp_path)
        follow, link = rig.follow, rig.link
        t0 = time.monotonic()
        rig.start_bridge()
        wait_for(lambda: status_since(follow, BRIDGE, t0, 'torque disabled'), 60.0,
                 'the bridge to handshake (torque disabled until a command)')
        controller = rig.start_controller('controller_0')
        rig.wait_enabled()
        # The controller's hold takes over from the drive's (0.7 mm) within a second.
        taken = wait_samples(follow, time.monotonic(), int(rig.rate), 'the takeover')
        held = joint1_over(follow, taken[-1]['rx'], 1.0, rig.rate, "the controller's hold")
        margin("joint 1 in the controller's hold (link)", max(held) - min(held), 1e-3)
        assert max(held) - min(held) < 1e-3, held[:3]

        # The controller dies: the safe output, and the drive holds.
        t_kill = kill(controller)
        wait_for(lambda: 'safe output sent' in rig.bridge_log(), 10.0,
                 'the bridge to send the safe output')
        after = joint1_over(follow, t_kill + 0.2, 0.8, rig.rate, "the drive's hold")
        margin("joint 1 in the drive's hold (link)", max(after) - min(after), 1e-3)
        assert max(after) - min(after) < 1e-3, (min(after), max(after))
        # Reported at once; a starved host may deliver it late, its 1 Hz report at the latest.
        wait_for(lambda: status_since(follow, BRIDGE, t_kill, 'torque disabled'), 3.0,
                 'the bridge to report torque disabled')

        # The port dies: reported, and joint_states stops.
        rig.start_controller('controller_1')
        t_lost = kill(rig.emulator)
        wait_for(lambda: status_since(follow, BRIDGE, t_lost, 'no link', level=2), 10.0,
                 'the bridge to report the lost port')
        assert states_stopped(follow, t_lost + 0.3, 1.0, 'the lost port') == 0
        assert 'lost' in rig.bridge_log()

        # It comes back: reconnected, handshaken, driven again by the fresh commands.
        link.unlink(missing_ok=True)
        t_back = time.monotonic()
        rig.start_emulator('emulator_1')
        wait_for(lambda: 'reconnected' in rig.bridge_log(), 30.0, 'the bridge to reconnect')
        rig.wait_enabled(30.0)
        taken = wait_samples(follow, t_back, int(rig.rate), 'the states again')
        held = joint1_over(follow, taken[-1]['rx'], 1.0, rig.rate, 'the hold again')
        margin('joint 1 held after the reconnect', max(held) - min(held), 1e-3)
        assert max(held) - min(held) < 1e-3
        # The link's figures are in /diagnostics (a status line per report).
        assert any(s['name'].endswith(BRIDGE) for s in samples(follow) if 'name' in s)


def test_lockstep_through_the_pty_tracks_as_the_mock_plant_does(tmp_path):
    """The default rectangle in lockstep: mock plant, emulator ideal, emulator realistic.

    controller -> bridge -> pty -> emulator -> pty -> bridge, every tick. With the ideal
    actuator chain the wire's fixed point (1 uN.m torques; encoder counts; 8 counts/s
    velocities) is the only difference from the mock plant: the max joint errors agree
    within 1e-4 rad (measured: 1e-5). With the realistic chain (a 4000-level PWM as the
    current-regulating bridge's reference, the supply's headroom against the back-EMF,
    the current sensor) it tracks within the paper's 0.075 rad (measured: 0.039 on joint
    5, whose drive's step is 12.5 mN.m). The mock plant's run is the golden one
    (``data/metrics_1lap_golden.json``, which test_ros_graph's lockstep run equals to the
    bit); the two emulator runs go side by side, each on its domain.
    """
    mock = json.loads((DATA / 'metrics_1lap_golden.json').read_text())
    with ThreadPoolExecutor(max_workers=2) as pool:
        futures = {a: pool.submit(experiment, tmp_path / a, new_domain_id(), '--mode',
                                  'lockstep', '--plant', 'emulator', '--actuators', a)
                   for a in ('ideal', 'realistic')}
    ideal_run, ideal = futures['ideal'].result()
    assert ideal_run.returncode == 0, ideal_run.stdout + ideal_run.stderr
    assert ideal['plant'] == 'emulator' and 'max_abs_joint_error_true_rad' not in ideal
    assert ideal['ticks'] == ideal['expected_ticks'] == mock['ticks']
    differences = [abs(a - b) for a, b in zip(ideal['max_abs_joint_error_rad'],
                                              mock['max_abs_joint_error_rad'], strict=True)]
    assert max(differences) < 1e-4, differences
    real_run, real = futures['realistic'].result()
    assert real_run.returncode == 0, real_run.stdout + real_run.stderr
    assert max(real['max_abs_joint_error_rad']) < 0.075, real
    # Not the mock's: the actuators quantize and saturate.
    assert max(real['max_abs_joint_error_rad']) > 10 * max(mock['max_abs_joint_error_rad'])
    log = (tmp_path / 'realistic' / 'logs' / 'anat_mcu_emulator.log').read_text()
    assert '0 NAKs, 0 watchdog trips' in log, log


def test_realtime_through_the_emulator_at_500hz(tmp_path, host):
    """Real time at 500 Hz and 1 Mbaud, the ideal chain: the link is whole and safe.

    The bridge composed with the controller, the emulator in its own process. What
    holds at any speed of the host: the run finishes (with its figures, or on a host too
    slow for the gains with the controller's safe hold through the motion, exit 2
    saying so), every effort commanded and reported is finite and within the limits,
    and the bag reads back whole; with figures, no frame arrived corrupted (no CRC
    error) and cycles completed. Its timing and tracking are figures (``make bench``
    states them).
    """
    domain = new_domain_id()
    rate = 500.0
    run, metrics = experiment(tmp_path / 'rt', domain, '--mode', 'realtime', '--rate',
                              f'{rate:g}', '--plant', 'emulator', '--actuators', 'ideal',
                              bag=True)
    held_through = 'the controller never tracked the reference' in run.stderr
    assert run.returncode == 0 or (run.returncode == 2 and held_through), \
        run.stdout + run.stderr
    print('tracked:', not held_through)
    assert_efforts_safe(tmp_path / 'rt' / 'bag')
    if held_through:
        return
    assert metrics['control_rate_hz'] == rate
    loop = metrics['loop']
    print('the link (figures, not bounds):', loop)
    print('largest tracking error [m, rad] (a figure):', metrics['max_abs_joint_error_rad'])
    assert loop['states'] > 0 and loop['crc_errors'] == 0, loop
    assert loop['answered_on_time'] + loop['answered_late'] > 0, loop
    assert set(metrics['cpu_fraction']) == {'anat_mcu_emulator', 'anat_loop', 'anat_reference',
                                            'anat_viz', 'anat_record'}


def test_a_silent_bridge_trips_the_mcu_watchdog_which_holds(tmp_path, host):
    """SIGSTOP the bridge for 1 s: the MCU's watchdog takes its reaction ('hold').

    Joint 1 is where it was when the bridge stopped (within 1 mm) once it resumes, and
    the MCU's FAULT 4 (watchdog) shows in the bridge's log and /diagnostics. The STATE
    frames that waited in the port's buffer meanwhile are not published as new: no
    burst of joint_states after the resume (a controller fed 150 ms of old states at
    once would shake joint 1 by millimetres).
    """
    with ExitStack() as stack:
        rig = Link(stack, tmp_path)
        follow = rig.follow
        bridge = rig.start_bridge()
        rig.start_controller('controller')
        rig.wait_enabled()
        taken = wait_samples(follow, time.monotonic(), int(rig.rate), 'the takeover')
        before = joint1_over(follow, taken[-1]['rx'], 0.5, rig.rate, 'the hold')
        os.killpg(bridge.pid, signal.SIGSTOP)
        t_stop = time.monotonic()
        try:
            time.sleep(1.0)  # the fault itself: a bridge stopped for 1 s, not a wait
        finally:
            os.killpg(bridge.pid, signal.SIGCONT)
        wait_for(lambda: 'FAULT code 4' in rig.bridge_log(), 10.0, "the MCU's watchdog FAULT")
        wait_for(lambda: status_since(follow, BRIDGE, t_stop, 'FAULT code 4'), 10.0,
                 'the FAULT in /diagnostics')
        after = joint1_over(follow, t_stop + 1.0, 0.5, rig.rate, 'the states after it')
        resumed = np.array([x['rx'] for x in samples(follow)
                            if 'q' in x and x['rx'] > t_stop + 0.5])
        # At 500 Hz, 5 states in 10 ms; a buffer replayed at once would be tens.
        burst = max(np.searchsorted(resumed, resumed + 0.01) - np.arange(len(resumed)))
        assert burst <= 0.01 * rig.rate + 7, burst
        margin('joint 1 through the watchdog', max(abs(after[0] - before[-1]),
                                                   max(after) - min(after)), 1e-3)
        assert abs(after[0] - before[-1]) < 1e-3 and max(after) - min(after) < 1e-3, (
            before[-1], after[0], min(after), max(after))


def test_lifecycle_transitions_drive_the_link(tmp_path, host):
    """autostart false: unconfigured until configure; activate enables, deactivate holds.

    ``ros2 lifecycle set`` as a probe does it: configure opens and handshakes (states
    flow, torque stays disabled, the controller's commands are not sent); activate lets
    them through (the MCU reports ENABLED); deactivate sends the safe output (the drive
    holds joint 1 within 1 mm); cleanup closes the port (the states stop).
    """
    def transition(name: str, state: str) -> float:
        result = probe(rig.domain, 'lifecycle', BRIDGE, name)
        answer = json.loads(result.stdout.strip().splitlines()[-1])
        assert answer['success'] and answer['state'] == state, (name, answer, result.stderr)
        return float(answer['t'])

    with ExitStack() as stack:
        rig = Link(stack, tmp_path)
        follow = rig.follow
        rig.start_bridge('autostart:=false')
        rig.start_controller('controller')
        # Unconfigured for 3 s of the probe's watch: the port is not open, no state flows.
        assert states_stopped(follow, time.monotonic(), 3.0, 'three unconfigured seconds') == 0
        assert not joint1_after(follow, 0.0, time.monotonic())
        assert 'firmware' not in rig.bridge_log()

        t_configured = transition('configure', 'inactive')
        wait_for(lambda: bool(joint1_after(follow, t_configured, time.monotonic())), 10.0,
                 'states after configure')
        wait_for(lambda: status_since(follow, BRIDGE, t_configured, 'torque disabled'),
                 10.0, 'the report of the inactive link')
        assert not rig.enabled_since(t_configured)  # inactive: no command goes out

        t_active = transition('activate', 'active')
        rig.wait_enabled(10.0)

        wait_samples(follow, time.monotonic(), int(rig.rate), 'the active link')
        t_inactive = transition('deactivate', 'inactive')
        wait_for(lambda: 'safe output sent (deactivated)' in rig.bridge_log(), 10.0,
                 'the safe output')
        held = joint1_over(follow, t_inactive + 0.3, 1.0, rig.rate, "the drive's hold")
        margin("joint 1 in the drive's hold (deactivated)", max(held) - min(held), 1e-3)
        assert max(held) - min(held) < 1e-3
        assert t_active < t_inactive

        t_clean = transition('cleanup', 'unconfigured')
        assert states_stopped(follow, t_clean + 0.3, 1.0, 'the closed port') == 0
