"""rosbag2 bags written and read with ``rosbags``: MCAP (default) or sqlite3 storage.

The writer takes the serialized CDR bytes a subscription received (rclpy's ``raw=True``)
and stores them unchanged, with the message definitions of ROS 2 Jazzy (the schemas
Foxglove and ``ros2 bag`` need), each topic's offered QoS profiles and a complete
``metadata.yaml`` (written when the bag is closed, as rosbag2 does). Storage failures
(an unwritable folder, a full disk) become :class:`BagError` with the path and the
reason. The reader yields deserialized messages (``rosbags`` classes with the fields of
the ROS messages) for the report and the player. Pure: no rclpy; QoS arrives as plain
:class:`QosSpec` values.
"""

from __future__ import annotations

import argparse
import errno
import functools
import importlib
import sys
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import Reader, StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from anat_description.errors import AnatError

#: The storage plugins a bag can be written with; the first is the default (rosbag2's
#: default since Iron).
STORAGES: dict[str, StoragePlugin] = {'mcap': StoragePlugin.MCAP,
                                      'sqlite3': StoragePlugin.SQLITE3}
#: rosbag2's metadata version of Jazzy.
BAG_VERSION: Literal[9] = 9
#: A QoS duration left at the middleware's default (rmw's RMW_DURATION_UNSPECIFIED).
_UNSET = QosTime(sec=0, nsec=0)


class BagError(AnatError):
    """A bag that cannot be written or read: the path and the reason."""


@dataclass(frozen=True)
class QosSpec:
    """One publisher's offered QoS, as plain values (from rclpy's TopicEndpointInfo).

    ``reliable`` (else best effort), ``transient_local`` (else volatile), ``depth`` of a
    keep-last history; 0 when it is not known: discovery does not carry a remote
    publisher's history (rosbag2 records it as 'unknown', depth 0, too).
    """

    reliable: bool
    transient_local: bool
    depth: int

    def to_rosbags(self) -> Qos:
        """The profile in rosbags' (and metadata.yaml's) terms."""
        return Qos(
            history=QosHistory.KEEP_LAST if self.depth > 0 else QosHistory.UNKNOWN,
            depth=max(self.depth, 0),
            reliability=(QosReliability.RELIABLE if self.reliable
                         else QosReliability.BEST_EFFORT),
            durability=(QosDurability.TRANSIENT_LOCAL if self.transient_local
                        else QosDurability.VOLATILE),
            deadline=_UNSET, lifespan=_UNSET,
            liveliness=QosLiveliness.AUTOMATIC, liveliness_lease_duration=_UNSET,
            avoid_ros_namespace_conventions=False)


@functools.cache
def typestore() -> Any:
    """The message types of ROS 2 Jazzy (definitions and RIHS01 hashes); built once."""
    return get_typestore(Stores.ROS2_JAZZY)


def _reason(exc: BaseException) -> str:
    if isinstance(exc, OSError) and exc.errno == errno.ENOSPC:
        return 'no space left on the device'
    return str(exc) or type(exc).__name__


class BagWriter:
    """A rosbag2 bag being written at ``path`` (a new folder) with ``storage``.

    ``add_topic`` registers a topic once (later calls return the same topic), ``write``
    stores one message's CDR bytes at a receive time [ns], ``close`` finishes the file
    and writes ``metadata.yaml``. Counts per topic are kept for the caller's report.
    """

    def __init__(self, path: Path, storage: str = 'mcap',
                 custom_data: dict[str, str] | None = None) -> None:
        """Create the bag folder; BagError if it exists or cannot be created."""
        if storage not in STORAGES:
            raise BagError(f'storage {storage!r} must be one of {list(STORAGES)}')
        self.path = Path(path)
        self.storage = storage
        self.types = typestore()
        self.connections: dict[str, Any] = {}
        self.counts: dict[str, int] = {}
        self.closed = False
        if self.path.exists():
            raise BagError(f'cannot write the bag {self.path}: it exists already (a bag '
                           'is never overwritten)')
        self._writer = Writer(self.path, version=BAG_VERSION, storage_plugin=STORAGES[storage])
        for key, value in (custom_data or {}).items():
            self._writer.set_custom_data(key, str(value))
        try:
            self._writer.open()
        except Exception as exc:  # noqa: BLE001 - OSError or rosbags' WriterError
            raise BagError(f'cannot write the bag {self.path}: {_reason(exc)}') from None

    def knows(self, msgtype: str) -> bool:
        """Whether ``msgtype`` ('pkg/msg/Name') has a definition to store."""
        return msgtype in self.types.types

    def add_topic(self, topic: str, msgtype: str, offered: Sequence[QosSpec] = ()) -> None:
        """Register ``topic`` of ``msgtype`` with the publishers' ``offered`` QoS."""
        if topic in self.connections:
            return
        if not self.knows(msgtype):
            raise BagError(f'{topic}: no message definition of {msgtype} among the ROS 2 '
                           'Jazzy types; not recorded')
        self.connections[topic] = self._writer.add_connection(
            topic, msgtype, typestore=self.types,
            offered_qos_profiles=[q.to_rosbags() for q in offered])
        self.counts[topic] = 0

    def write(self, topic: str, t_ns: int, data: bytes | memoryview) -> None:
        """Store ``data`` (CDR) of a registered topic received at ``t_ns`` [ns]."""
        try:
            self._writer.write(self.connections[topic], int(t_ns), data)
        except OSError as exc:
            raise BagError(f'cannot write the bag {self.path}: {_reason(exc)}') from None
        self.counts[topic] += 1

    def close(self) -> None:
        """Finish the storage file and write metadata.yaml (once)."""
        if self.closed:
            return
        self.closed = True
        try:
            self._writer.close()
        except OSError as exc:
            raise BagError(f'cannot finish the bag {self.path}: {_reason(exc)}') from None


@dataclass(frozen=True)
class BagMessage:
    """One message read back: ``topic``, ``msgtype``, receive time ``t_ns`` [ns], ``msg``."""

    topic: str
    msgtype: str
    t_ns: int
    msg: Any


class BagReader:
    """A rosbag2 bag (MCAP or sqlite3) opened for reading; BagError if it cannot be."""

    def __init__(self, path: Path) -> None:
        """Open ``path`` (the bag's folder)."""
        self.path = Path(path)
        self.types = typestore()
        try:
            self._reader = Reader(self.path)
            self._reader.open()
        except Exception as exc:  # noqa: BLE001 - rosbags raises its own errors
            raise BagError(f'cannot read the bag {self.path}: {_reason(exc)}') from None

    @property
    def topics(self) -> dict[str, str]:
        """topic -> message type."""
        return {c.topic: c.msgtype for c in self._reader.connections}

    @property
    def counts(self) -> dict[str, int]:
        """topic -> number of messages, from the bag's metadata."""
        out: dict[str, int] = {}
        for c in self._reader.connections:
            out[c.topic] = out.get(c.topic, 0) + c.msgcount
        return out

    @property
    def custom_data(self) -> dict[str, str]:
        """The key/value pairs the recorder stored in metadata.yaml."""
        storage = getattr(self._reader, 'storage', None)
        metadata = getattr(storage, 'metadata', None)
        return dict(getattr(metadata, 'custom', None) or {})

    def offered_qos(self, topic: str) -> list[QosSpec]:
        """The QoS profiles the topic's publishers offered when it was recorded."""
        out = []
        for c in self._reader.connections:
            if c.topic == topic:
                for q in getattr(c.ext, 'offered_qos_profiles', ()):
                    out.append(QosSpec(reliable=q.reliability == QosReliability.RELIABLE,
                                       transient_local=(q.durability
                                                        == QosDurability.TRANSIENT_LOCAL),
                                       depth=int(q.depth)))
        return out

    def raw(self, topics: Iterable[str] | None = None) -> Iterator[tuple[str, str, int, bytes]]:
        """(topic, msgtype, t_ns, CDR bytes) in receive-time order."""
        wanted = set(topics) if topics is not None else None
        connections = [c for c in self._reader.connections
                       if wanted is None or c.topic in wanted]
        for connection, t_ns, data in self._reader.messages(connections=connections):
            yield connection.topic, connection.msgtype, t_ns, data

    def messages(self, topics: Iterable[str] | None = None) -> Iterator[BagMessage]:
        """The messages deserialized, in receive-time order."""
        for topic, msgtype, t_ns, data in self.raw(topics):
            yield BagMessage(topic, msgtype, t_ns, deserialize(self.types, data, msgtype))


    def close(self) -> None:
        """Release the file."""
        self._reader.close()

    def __enter__(self) -> BagReader:
        """Context manager: the reader itself."""
        return self

    def __exit__(self, *exc: object) -> None:
        """Close on leaving the block."""
        self.close()


def message_class(msgtype: str) -> type:
    """'pkg/msg/Name' -> the generated rclpy message class, imported on the call.

    For the tools that publish or subscribe a bag's types (``anat_play``,
    ``anat_record``).
    """
    package, kind, name = msgtype.split('/')
    return getattr(importlib.import_module(f'{package}.{kind}'), name)


def deserialize(types: Any, data: bytes | memoryview, msgtype: str) -> Any:
    """One CDR message of ``msgtype``; bytes after its end are ignored.

    A buffer may be longer than the message (rclpy's ``serialize_message`` hands out
    its whole buffer, 8 bytes more for a JointState): the message ends where its
    definition says, as the middleware reads it.
    """
    raw = bytes(data)
    if len(raw) < 4 or raw[:2] not in (b'\x00\x00', b'\x00\x01'):
        raise BagError(f'a {msgtype} message is not CDR (encapsulation {raw[:4].hex()})')
    definition = types.get_msgdef(msgtype)
    read = definition.deserialize_cdr_le if raw[1] else definition.deserialize_cdr_be
    try:
        message, _ = read(raw[4:], 0, definition.cls, types)
    except Exception as exc:  # noqa: BLE001 - struct, unicode and value errors
        raise BagError(f'a {msgtype} message does not decode: {exc}') from None
    return message


def run_bag_tool(parser: argparse.ArgumentParser,
                 run: Callable[[argparse.Namespace, list[str]], int],
                 argv: Sequence[str] | None) -> int:
    """``main()`` of a bag tool: its options before ``--ros-args``, a BagError as exit 2.

    ``run(args, ros_args)`` does the work; the ROS arguments (remaps, parameters) go to
    its node. The tool's name is ``parser.prog``.
    """
    given = list(sys.argv[1:] if argv is None else argv)
    ros_args = given[given.index('--ros-args'):] if '--ros-args' in given else []
    args = parser.parse_args(given[:len(given) - len(ros_args)])
    try:
        return run(args, ros_args)
    except BagError as exc:
        print(f'{parser.prog}: {exc}', file=sys.stderr)
        return 2
