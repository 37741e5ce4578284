"""The host's side of the microcontroller link, pure: calibration, conversions, figures.

The bridge node (``anat_serial_bridge``) is a thin shell around this:

- :class:`Calibration`: per joint, the name the MCU's joint i has in the robot model,
  the direction (+1/-1), the offset [m, rad] of count 0, the counts per unit (0: the
  IDENT's) and the torque per amp [N/A, N.m/A] that turns a measured current into an
  effort. Read from a YAML file; the defaults are the emulator's assumed drives
  (:mod:`anat_hw_bridge.actuator`).
- :func:`check_ident`: the handshake's refusals (version, joint count, scaling the
  calibration disagrees with), each a sentence that says what to change.
- :class:`LinkCodec`: STATE -> (q, v, effort) in model units; torques -> COMMAND in
  fixed point, clamped to the URDF effort limits (and counted).
- :class:`RoundTrip`: the command-to-state round trip from the seq each STATE echoes.

Pure (no rclpy, no serial port, no clock: times are arguments).
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from anat_description.errors import ConfigError, ProtocolError
from anat_description.model import AnatModel
from anat_hw_bridge import protocol as p
from anat_hw_bridge.actuator import anat_drives

I32 = 2**31 - 1


@dataclass(frozen=True)
class JointCalibration:
    """One MCU joint: its model name and how its counts and currents become units."""

    name: str
    direction: int = 1  # +1 or -1: the encoder's sense against the model's axis
    offset: float = 0.0  # [m, rad] joint position at count 0
    counts_per_unit: float = 0.0  # [counts/m, counts/rad]; 0: from IDENT
    torque_per_amp: float = 1.0  # [N/A, N.m/A] k_t x gear of the drive

    def __post_init__(self) -> None:
        """Check the fields; ConfigError naming the joint and the rule."""
        if self.direction not in (1, -1):
            raise ConfigError(f'calibration of {self.name}: direction = {self.direction} '
                              'must be 1 or -1')
        for field, value in (('offset', self.offset), ('counts_per_unit', self.counts_per_unit),
                             ('torque_per_amp', self.torque_per_amp)):
            if not math.isfinite(value):
                raise ConfigError(f'calibration of {self.name}: {field} = {value} must be '
                                  'finite')
        if self.counts_per_unit < 0 or self.torque_per_amp <= 0:
            raise ConfigError(f'calibration of {self.name}: counts_per_unit must be >= 0 '
                              'and torque_per_amp > 0')


@dataclass(frozen=True)
class Calibration:
    """The MCU's joints in order (joint i of the frames is ``joints[i]``)."""

    joints: tuple[JointCalibration, ...]

    @classmethod
    def default(cls, anat: AnatModel) -> Calibration:
        """The model's active joints in order, the emulator's assumed drives."""
        drives = anat_drives(anat.prismatic())
        return cls(tuple(JointCalibration(name, torque_per_amp=d.torque_constant * d.gear)
                         for name, d in zip(anat.joint_names, drives, strict=True)))

    @classmethod
    def from_yaml(cls, path: str | Path, anat: AnatModel) -> Calibration:
        """Read ``joints: [{name, direction, offset, counts_per_unit, torque_per_amp}]``.

        Fields left out take the defaults of :meth:`default` for that joint name.
        """
        try:
            data = yaml.safe_load(Path(path).read_text())
        except (OSError, yaml.YAMLError) as exc:
            raise ConfigError(f'calibration file {path}: {exc}') from None
        entries = data.get('joints') if isinstance(data, Mapping) else None
        if not isinstance(entries, list) or not entries:
            raise ConfigError(f"calibration file {path}: needs a list 'joints' of "
                              '{name, direction, offset, counts_per_unit, torque_per_amp}')
        defaults = {j.name: j for j in cls.default(anat).joints}
        joints = []
        for entry in entries:
            if not isinstance(entry, Mapping) or 'name' not in entry:
                raise ConfigError(f'calibration file {path}: every joint needs a name')
            unknown = set(entry) - {'name', 'direction', 'offset', 'counts_per_unit',
                                    'torque_per_amp'}
            if unknown:
                raise ConfigError(f'calibration file {path}: unknown keys {sorted(unknown)}')
            base = defaults.get(str(entry['name']))
            if base is None:
                raise ConfigError(f"calibration file {path}: joint {entry['name']!r} is not "
                                  f'an active joint of the model {list(anat.joint_names)}')
            values: dict[str, Any] = {**base.__dict__, **entry}
            joints.append(JointCalibration(str(values['name']), int(values['direction']),
                                           float(values['offset']),
                                           float(values['counts_per_unit']),
                                           float(values['torque_per_amp'])))
        names = [j.name for j in joints]
        if sorted(names) != sorted(anat.joint_names):
            raise ConfigError(f'calibration file {path}: joints {names} must name each active '
                              f'joint {list(anat.joint_names)} once')
        return cls(tuple(joints))


def check_ident(ident: p.Ident, calibration: Calibration, anat: AnatModel) -> None:
    """Refuse an IDENT the host cannot drive; ProtocolError says what disagrees."""
    if ident.version != p.PROTOCOL_VERSION:
        raise ProtocolError(f'the MCU speaks protocol version {ident.version}, this bridge '
                            f'{p.PROTOCOL_VERSION}: update the firmware or the bridge',
                            p.NAK_VERSION)
    if len(ident.joints) != len(calibration.joints):
        raise ProtocolError(f'the MCU drives {len(ident.joints)} joints, the model '
                            f'{len(calibration.joints)} ({[j.name for j in calibration.joints]})')
    prismatic = dict(zip(anat.joint_names, anat.prismatic(), strict=True))
    for i, (scale, cal) in enumerate(zip(ident.joints, calibration.joints, strict=True)):
        if scale.prismatic != bool(prismatic[cal.name]):
            kind = 'prismatic' if scale.prismatic else 'revolute'
            raise ProtocolError(f'MCU joint {i} is {kind}, but it is mapped onto {cal.name}, '
                                'which is not')
        if min(scale.counts_per_unit, scale.torque_lsb, scale.current_lsb,
               scale.velocity_lsb) <= 0:
            raise ProtocolError(f'MCU joint {i} announces a zero scale: {scale}')
        if cal.counts_per_unit:
            mine = cal.counts_per_unit * (1.0 if scale.prismatic else 2.0 * math.pi)
            if abs(mine - scale.counts_per_unit) > 0.5:
                raise ProtocolError(f'{cal.name}: the calibration has {mine:.0f} counts per '
                                    f'{"metre" if scale.prismatic else "revolution"}, the MCU '
                                    f'{scale.counts_per_unit}')


class LinkCodec:
    """Frames <-> model-ordered arrays for one handshake's IDENT and a calibration."""

    def __init__(self, ident: p.Ident, calibration: Calibration, anat: AnatModel) -> None:
        """``check_ident`` first; then the per-joint factors, in model order."""
        check_ident(ident, calibration, anat)
        self.names = tuple(j.name for j in calibration.joints)  # MCU order
        self.order = np.array([anat.index(name) for name in self.names])  # MCU i -> model
        cal = calibration.joints
        scales = ident.joints
        per_unit = np.array([s.counts_per_unit / (1.0 if s.prismatic else 2.0 * math.pi)
                             for s in scales])  # counts per m or rad
        self.direction = np.array([c.direction for c in cal], dtype=float)
        self.offset = np.array([c.offset for c in cal])
        self.position_lsb = self.direction / per_unit  # [m, rad] per count
        self.velocity_lsb = self.direction * np.array([s.velocity_lsb for s in scales]) / per_unit
        self.effort_lsb = self.direction * np.array(
            [s.current_lsb * 1e-6 * c.torque_per_amp for s, c in zip(scales, cal, strict=True)])
        self.torque_lsb = np.array([s.torque_lsb * 1e-6 for s in scales])  # [N, N.m]
        limits = np.asarray(anat.model.effortLimit, dtype=float)
        self.effort_limit = limits[self.order]
        self.n = len(scales)

    def joint_values(self, state: p.State) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q [m, rad], v [m/s, rad/s], effort [N, N.m]) in model order."""
        raw = np.array([(j.count, j.velocity, j.current) for j in state.joints], dtype=float)
        q = np.empty(self.n)
        v = np.empty(self.n)
        effort = np.empty(self.n)
        q[self.order] = raw[:, 0] * self.position_lsb + self.offset
        v[self.order] = raw[:, 1] * self.velocity_lsb
        effort[self.order] = raw[:, 2] * self.effort_lsb
        return q, v, effort

    def command(self, tau: np.ndarray, flags: int) -> tuple[p.Command, int]:
        """COMMAND for ``tau`` [N, N.m] in model order; and how many joints were clamped.

        A non-finite torque is a ProtocolError (it is never sent); one beyond the URDF
        effort limit is clamped to it.
        """
        mcu_tau = np.asarray(tau, dtype=float)[self.order] * self.direction
        if not np.all(np.isfinite(mcu_tau)):
            raise ProtocolError(f'non-finite torque {np.asarray(tau).tolist()}: not sent')
        clamped = np.clip(mcu_tau, -self.effort_limit, self.effort_limit)
        counts = np.clip(np.round(clamped / self.torque_lsb), -I32, I32).astype(np.int64)
        return p.Command(flags, tuple(int(c) for c in counts)), int(
            np.count_nonzero(clamped != mcu_tau))

    def safe(self) -> p.Command:
        """The safe output: no ENABLE, zero torques; the drive holds on its own."""
        return p.Command(0, (0,) * self.n)


class RoundTrip:
    """Command -> state round trips [s], from the command seq each STATE echoes."""

    def __init__(self, keep: int = 2000) -> None:
        """No command sent yet; the last ``keep`` round trips are kept."""
        self.sent: dict[int, float] = {}
        self.samples: deque[float] = deque(maxlen=keep)
        self.last_echo: int | None = None

    def command_sent(self, seq: int, t: float) -> None:
        """A COMMAND with ``seq`` left at ``t`` [s]."""
        self.sent[seq] = t

    def state_received(self, command_seq: int, t: float) -> None:
        """A STATE echoing ``command_seq`` arrived at ``t`` [s]: the first echo counts."""
        if command_seq == self.last_echo:
            return
        self.last_echo = command_seq
        sent = self.sent.pop(command_seq, None)
        if sent is not None:
            self.samples.append(t - sent)
        if len(self.sent) > 256:  # the seq wrapped: what was never echoed is gone
            self.sent.clear()

    def percentiles(self) -> tuple[float, float] | None:
        """(p50, p99) [s] of the kept round trips, or None."""
        if not self.samples:
            return None
        values = np.fromiter(self.samples, dtype=float)
        return float(np.percentile(values, 50)), float(np.percentile(values, 99))

