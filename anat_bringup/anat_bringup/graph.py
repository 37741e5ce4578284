"""The ANAT graph, defined once: which nodes, from which packages, with which parameters.

``anat_experiment``, the launch file and ``anat_offline_sim`` all start from
:func:`plan_graph`: it reads the user's parameter file as the nodes will (``/**``,
``/**/<node>``, ``/<ns>/<node>``), adds what the graph itself sets (mode, rate,
``use_sim_time``, the laps), and solves the plant's start configuration: the IK's start
solution for the rectangle's start corner, so that the tool begins on the path. Pure:
no rclpy, no launch; each user turns the plan into processes, launch actions or an
offline loop.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from anat_control.controller_params import CONTROLLER_SPEC
from anat_control.ik import ClikIntegrator
from anat_control.ik_params import IK_SPEC
from anat_description.errors import ConfigError
from anat_description.model import AnatModel
from anat_hw_bridge.mock_plant_params import MOCK_PLANT_SPEC
from anat_hw_bridge.serial_bridge_params import SERIAL_BRIDGE_SPEC
from anat_ros_util.model_params import model_from_values
from anat_ros_util.param_files import node_parameters, read_parameter_file
from anat_ros_util.params import NodeSpec
from anat_trajectory.rectangle import Rectangle
from anat_trajectory.trajectory_params import TRAJECTORY_SPEC
from anat_viz.markers_params import MARKERS_SPEC
from anat_viz.state_publisher_params import STATE_PUBLISHER_SPEC

#: 'lockstep': the plant owns the simulation time (/clock); 'realtime': the wall clock.
MODES = ('lockstep', 'realtime')
#: How the nodes share processes (each process spins one executor):
#: 'composed': the 1 kHz loop, plant and controller, in one process (as ros2_control runs
#: hardware and controllers), the reference pipeline, IK and trajectory, in another, so
#: that on two cores the loop has one to itself; 'one_process': all four in one;
#: 'processes': one process per node, as ``ros2 run`` starts them.
LAYOUTS = ('composed', 'processes', 'one_process')
#: The executable that composes nodes into one process.
GRAPH_EXECUTABLE = 'anat_graph'


@dataclass(frozen=True)
class GraphNode:
    """One node of the graph: name, package, executable, module, node class and spec."""

    name: str
    package: str
    executable: str
    module: str
    node_class: str
    spec: NodeSpec[Any]


#: In start order: the loop first, the trajectory last (its timeline starts the motion).
NODES: tuple[GraphNode, ...] = (
    GraphNode('anat_mock_plant', 'anat_hw_bridge', 'anat_mock_plant',
              'anat_hw_bridge.mock_plant_node', 'MockPlantNode', MOCK_PLANT_SPEC),
    GraphNode('anat_controller', 'anat_control', 'anat_controller',
              'anat_control.controller_node', 'ControllerNode', CONTROLLER_SPEC),
    GraphNode('anat_ik', 'anat_control', 'anat_ik', 'anat_control.ik_node', 'IkNode',
              IK_SPEC),
    GraphNode('anat_rectangle_trajectory', 'anat_trajectory', 'anat_rectangle_trajectory',
              'anat_trajectory.trajectory_node', 'RectangleTrajectoryNode',
              TRAJECTORY_SPEC),
)
PLANT, CONTROLLER, IK, TRAJECTORY = (n.name for n in NODES)
#: The hardware link, which takes the mock plant's place in front of a microcontroller
#: (the emulator's or the robot's).
SERIAL_BRIDGE = GraphNode('anat_serial_bridge', 'anat_hw_bridge', 'anat_serial_bridge',
                          'anat_hw_bridge.serial_bridge_node', 'SerialBridgeNode',
                          SERIAL_BRIDGE_SPEC)
BRIDGE = SERIAL_BRIDGE.name
#: The robot in the ROS world, beside the loop: robot_description, /tf and /tf_static
#: from joint_states, as robot_state_publisher publishes them (``state_publisher``).
STATE_PUBLISHER_NODE = GraphNode('anat_state_publisher', 'anat_viz', 'anat_state_publisher',
                                 'anat_viz.state_publisher_node', 'StatePublisherNode',
                                 STATE_PUBLISHER_SPEC)
STATE_PUBLISHER = STATE_PUBLISHER_NODE.name
#: The planned path and the measured tool trace as markers (``workspace_markers``).
MARKERS_NODE = GraphNode('anat_markers', 'anat_viz', 'anat_markers', 'anat_viz.markers_node',
                         'MarkersNode', MARKERS_SPEC)
MARKERS = MARKERS_NODE.name
#: The process of the robot as the ROS world sees it, beside the loop (composed layout).
VIZ_PROCESS = 'anat_viz'
#: Every node the graph can hold: a robot is the mock plant or the bridge.
ALL_NODES: tuple[GraphNode, ...] = (*NODES, SERIAL_BRIDGE, STATE_PUBLISHER_NODE, MARKERS_NODE)
#: What drives the robot side of the loop (``--plant``): the mock plant, the bridge in
#: front of the emulated microcontroller, the bridge in front of the C firmware under
#: simavr, or (any other value) the bridge on that port.
PLANTS = ('mock', 'emulator', 'firmware')
#: Plants this command starts itself, on a pty (the bridge opens it).
SIMULATED_MCUS = ('emulator', 'firmware')
#: [Hz] the C firmware's control rate (its period is compiled in: drive_table.h).
FIRMWARE_RATE = 1000.0


def graph_nodes(plant: str = 'mock') -> tuple[GraphNode, ...]:
    """The graph's nodes in start order: the mock plant's place is the bridge's if not mock."""
    return NODES if plant == 'mock' else (SERIAL_BRIDGE, *NODES[1:])


@dataclass(frozen=True)
class ProcessGroup:
    """The nodes one process runs; ``name`` names the process (and its log)."""

    name: str
    nodes: tuple[GraphNode, ...]

    @property
    def composed(self) -> bool:
        """Whether the process is an ``anat_graph`` of several nodes."""
        return len(self.nodes) > 1

    @property
    def runs_loop(self) -> bool:
        """Whether the process runs the 1 kHz loop (the plant or the controller)."""
        return any(node.name in (PLANT, BRIDGE, CONTROLLER) for node in self.nodes)

    @property
    def runs_viz(self) -> bool:
        """Whether the process runs only the viz nodes (state publisher, markers)."""
        return all(node in (STATE_PUBLISHER_NODE, MARKERS_NODE) for node in self.nodes)

    @property
    def runs_reference(self) -> bool:
        """Whether the process runs the reference pipeline (the IK or the trajectory)."""
        return any(node.name in (IK, TRAJECTORY) for node in self.nodes)

    def options(self, executor: str, loop_priority: int = 0, loop_cpus: str = '',
                other_cpus: str = '', viz_nice: int = 0) -> list[str]:
        """The process options: the executor; the loop's SCHED_FIFO priority and CPUs.

        ``loop_cpus`` and ``other_cpus`` are CPU lists ('' for no pinning) for the
        processes that run the loop and for the others; ``viz_nice`` the niceness of a
        process of viz nodes only (0: none).
        """
        options = ['--executor', executor]
        if loop_priority and self.runs_loop:
            options += ['--priority', str(loop_priority)]
        cpus = loop_cpus if self.runs_loop else other_cpus
        if cpus:
            options += ['--cpus', cpus]
        if viz_nice and self.runs_viz:
            options += ['--nice', str(viz_nice)]
        return options

    def command(self) -> tuple[str, list[str]]:
        """The Python module to run and its options (before the executor's)."""
        if self.composed:
            return 'anat_bringup.graph_cli', ['--nodes', ','.join(n.name for n in self.nodes)]
        return self.nodes[0].module, []


def process_groups(layout: str, plant: str = 'mock', viz: Sequence[GraphNode] = ()
                   ) -> tuple[ProcessGroup, ...]:
    """The processes of ``layout``, in start order (see :data:`LAYOUTS`).

    With the bridge (``plant`` not 'mock') the bridge takes the mock plant's place: in
    the composed layout it shares the loop's process with the controller, as a
    ros2_control hardware interface does. The ``viz`` nodes (the state publisher, the
    markers: :attr:`GraphPlan.viz_nodes`) come last; composed, in a process of their own
    (:data:`VIZ_PROCESS`), so that the state publisher's 1 kHz subscription of
    joint_states stays off the reference pipeline's.
    """
    check_layout(layout)
    nodes = graph_nodes(plant)
    world = tuple(viz)
    if layout == 'processes':
        return tuple(ProcessGroup(n.name, (n,)) for n in (*nodes, *world))
    if layout == 'one_process':
        return (ProcessGroup(GRAPH_EXECUTABLE, (*nodes, *world)),)
    groups = (ProcessGroup('anat_loop', nodes[:2]), ProcessGroup('anat_reference', nodes[2:]))
    if len(world) > 1:
        return (*groups, ProcessGroup(VIZ_PROCESS, world))
    return (*groups, *(ProcessGroup(n.name, (n,)) for n in world))


@dataclass(frozen=True)
class GraphPlan:
    """A planned run of the graph.

    ``overrides`` are the parameters the graph sets per node (on top of the user's
    file); ``values`` every parameter as each node will hold it. ``motion_s`` [s] is
    the planned hold plus laps; ``q_start`` [m, rad] the plant's start configuration.
    """

    mode: str
    rate: float  # [Hz]
    laps: int
    namespace: str
    params_file: Path | None
    anat: AnatModel
    overrides: dict[str, dict[str, Any]] = field(default_factory=dict)
    values: dict[str, dict[str, Any]] = field(default_factory=dict)
    motion_s: float = 0.0
    q_start: tuple[float, ...] = ()
    plant: str = 'mock'  # see PLANTS
    state_publisher: bool = True  # whether the graph runs anat_state_publisher

    @property
    def robot(self) -> str:
        """The node on the robot side of the loop: the mock plant or the bridge."""
        return PLANT if self.plant == 'mock' else BRIDGE

    @property
    def viz_nodes(self) -> tuple[GraphNode, ...]:
        """The nodes beside the loop: the state publisher (if run), the markers."""
        return ((STATE_PUBLISHER_NODE,) if self.state_publisher else ()) + (MARKERS_NODE,)

    @property
    def joints(self) -> tuple[str, ...]:
        """Active joint names in q order."""
        return self.anat.joint_names

    @property
    def controller(self) -> str:
        """The torque law the controller runs."""
        return str(self.values[CONTROLLER]['controller'])

    def config(self, node: str) -> Any:
        """The validated config ``node`` will build from its values."""
        spec = next(n.spec for n in ALL_NODES if n.name == node)
        return spec.config(self.values[node])

    def loop_priority(self, requested: int) -> int:
        """The loop's SCHED_FIFO priority: ``requested`` in real time, 0 in lockstep.

        Lockstep has no deadline: a real-time priority there would only starve the rest
        of the graph while the loop waits for it.
        """
        return requested if self.mode == 'realtime' else 0

    def parameter_file(self) -> dict[str, Any]:
        """The graph's own settings as a ROS parameters file (applied after the user's)."""
        return {f'/**/{name}': {'ros__parameters': params}
                for name, params in self.overrides.items()}

    def remappings(self) -> list[tuple[str, str]]:
        """Each simulated robot keeps its own clock, so lockstep runs can share a domain."""
        if self.namespace and self.mode == 'lockstep':
            return [('/clock', f'{self.namespace}/clock')]
        return []

    def launch_entries(self, shipped_config: Callable[[str, str], str], *,
                       layout: str = 'processes', executor: str = 'events',
                       loop_priority: int = 0, generated_file: str | None = None,
                       robot_state_publisher: bool = False) -> list[dict[str, Any]]:
        """Keyword arguments of the ``launch_ros.actions.Node`` actions of ``layout``.

        One entry per process of :func:`process_groups`, in start order.
        ``shipped_config(package, node)`` gives the path of a node's installed config
        YAML; the user's file and then the graph's settings override it. A process of
        several nodes is an ``anat_graph`` entry; it needs the graph's settings as a
        file, ``generated_file`` (:meth:`parameter_file` written out), since they differ
        per node. The processes of the loop ask for SCHED_FIFO ``loop_priority`` (0: no).
        With ``robot_state_publisher``, the graph's state publisher is ROS's own
        (``robot_state_publisher``, last), with the same parameters and so the same
        topics and frames.
        """
        user = [str(self.params_file)] if self.params_file is not None else []
        entries = []
        viz = [n for n in self.viz_nodes
               if not (robot_state_publisher and n is STATE_PUBLISHER_NODE)]
        for group in process_groups(layout, self.plant, viz):
            options = group.options(executor, loop_priority)
            if not group.composed:
                node = group.nodes[0]
                entries.append({'package': node.package, 'executable': node.executable,
                                'name': node.name, 'namespace': self.namespace,
                                'arguments': options,
                                'parameters': [shipped_config(node.package, node.name), *user,
                                               dict(self.overrides[node.name])],
                                'remappings': self.remappings()})
                continue
            if generated_file is None:
                raise ConfigError(f'the {layout} layout needs generated_file, the graph '
                                  'settings written out by parameter_file()')
            shipped = [shipped_config(node.package, node.name) for node in group.nodes]
            # No 'name': in one process it would rename every node to it.
            entries.append({'package': 'anat_bringup', 'executable': GRAPH_EXECUTABLE,
                            'namespace': self.namespace,
                            'arguments': [*group.command()[1], *options],
                            'parameters': [*shipped, *user, generated_file],
                            'remappings': self.remappings()})
        if self.state_publisher and robot_state_publisher:
            values = self.values[STATE_PUBLISHER]
            config = STATE_PUBLISHER_SPEC.build(values)  # the URDF text, '' resolved
            entries.append({'package': 'robot_state_publisher',
                            'executable': 'robot_state_publisher',
                            'name': 'robot_state_publisher', 'namespace': self.namespace,
                            'parameters': [{
                                'robot_description': config.robot_description,
                                'publish_frequency': config.publish_frequency,
                                'ignore_timestamp': config.ignore_timestamp,
                                'frame_prefix': config.frame_prefix,
                                'use_sim_time': self.mode == 'lockstep'}],
                            'remappings': self.remappings()})
        return entries


def check_layout(layout: str) -> str:
    """``layout`` if it is one of :data:`LAYOUTS`; ConfigError listing them otherwise."""
    if layout not in LAYOUTS:
        raise ConfigError(f'layout {layout!r} must be one of {list(LAYOUTS)}')
    return layout


def node_named(name: str) -> GraphNode:
    """The graph node called ``name``; ConfigError listing the names otherwise."""
    for node in ALL_NODES:
        if node.name == name:
            return node
    raise ConfigError(f'node {name!r} is not one of {[n.name for n in ALL_NODES]}')


def plan_graph(mode: str = 'lockstep', *, rate: float | None = None, laps: int | None = None,
               namespace: str = '', params_file: str | Path | None = None,
               recorders: int = 0,
               extra: Mapping[str, Mapping[str, Any]] | None = None,
               plant: str = 'mock', port: str | None = None,
               state_publisher: bool = True) -> GraphPlan:
    """Validate the choices, read the user's parameters, and solve the start state.

    ``rate`` [Hz] and ``laps`` default to the parameter file's (controller rate,
    trajectory laps), else the nodes' defaults. ``recorders`` is the number of
    listeners besides the IK that the trajectory waits for before its timeline starts;
    ``extra`` maps node names to parameters that override the file's (command options).
    ``plant``: 'mock', or the bridge on ``port`` ('emulator', 'firmware': the
    simulated microcontroller's pty; any other value is the port itself).
    ``state_publisher``: the graph runs anat_state_publisher, with the URDF the plant
    loads and, in a namespace, that namespace as its ``frame_prefix`` ('anat1/'), unless
    the user's file sets one. Raises ConfigError (or UnreachableTarget) with the reason.
    """
    if mode not in MODES:
        raise ConfigError(f'mode {mode!r} must be one of {list(MODES)}')
    path = Path(params_file) if params_file is not None else None
    files = read_parameter_file(path) if path is not None else {}
    ns = '/' + namespace.strip('/') if namespace.strip('/') else ''
    user = {node.name: {**node_parameters(files, node.name, ns),
                        **(extra or {}).get(node.name, {})} for node in ALL_NODES}
    rate = float(rate if rate is not None else
                 CONTROLLER_SPEC.resolve(user[CONTROLLER])['rate'])
    laps = int(laps if laps is not None else TRAJECTORY_SPEC.resolve(user[TRAJECTORY])['laps'])
    if laps < 1:
        raise ConfigError(f'laps = {laps} must be >= 1')
    sim_time = mode == 'lockstep'
    overrides: dict[str, dict[str, Any]] = {
        PLANT: {'mode': mode, 'rate': rate, 'use_sim_time': False},
        CONTROLLER: {'mode': mode, 'rate': rate, 'use_sim_time': sim_time},
        IK: {'use_sim_time': sim_time},
        TRAJECTORY: {'laps': laps, 'rate': rate, 'use_sim_time': sim_time,
                     'wait_for_subscribers': 1 + recorders},
    }
    if plant == 'firmware' and rate != FIRMWARE_RATE:
        raise ConfigError(f'rate = {rate:g} Hz: the firmware ticks at {FIRMWARE_RATE:g} Hz '
                          '(its period is compiled in: firmware/common/drive_table.h)')
    if plant != 'mock':
        if mode == 'lockstep' or plant in SIMULATED_MCUS:
            if abs(1e6 / rate - round(1e6 / rate)) > 1e-6:
                raise ConfigError(f'rate = {rate:g} Hz: the MCU period 1e6 / rate must be a '
                                  'whole number of microseconds')
        overrides[BRIDGE] = {'mode': mode, 'use_sim_time': False,
                             'port': port if port is not None else plant}
    nodes = graph_nodes(plant)
    if state_publisher:
        urdf_path = str(MOCK_PLANT_SPEC.resolve(user[PLANT])['urdf_path']
                        if plant == 'mock' else
                        SERIAL_BRIDGE_SPEC.resolve(user[BRIDGE])['urdf_path'])
        world: dict[str, Any] = {'use_sim_time': sim_time}
        if urdf_path:
            world['robot_description'] = _read_urdf(urdf_path)
        if ns and 'frame_prefix' not in user[STATE_PUBLISHER]:
            world['frame_prefix'] = ns.strip('/') + '/'
        overrides[STATE_PUBLISHER] = world
        nodes = (*nodes, STATE_PUBLISHER_NODE)
    overrides[MARKERS] = {'use_sim_time': sim_time}
    nodes = (*nodes, MARKERS_NODE)
    values = {node.name: node.spec.resolve({**user[node.name], **overrides[node.name]})
              for node in (*nodes, *NODES[:1])}
    # The start configuration is solved on the plant's model, as the nodes load it.
    anat = model_from_values(values[PLANT])
    trajectory = TRAJECTORY_SPEC.build(values[TRAJECTORY])
    rectangle = Rectangle(trajectory.rectangle)
    if trajectory.check_reach:
        rectangle.check_reachable(anat.workspace())
    if 'initial_positions' in user[PLANT]:
        q_start = tuple(MOCK_PLANT_SPEC.build(values[PLANT]).start_state(anat).tolist())
    else:
        ik = IK_SPEC.build(values[IK]).for_joints(anat.nq)
        start = rectangle.sample(0.0)
        q = ClikIntegrator(anat, ik.ik).start(start.x, start.x_dot, start.x_ddot).q
        q_start = tuple(float(v) for v in q)
        overrides[PLANT]['initial_positions'] = list(q_start)
        values[PLANT]['initial_positions'] = list(q_start)
    if plant != 'mock':
        del overrides[PLANT]  # not started: the bridge has its place
    return GraphPlan(mode, rate, laps, ns, path, anat, overrides, values,
                     trajectory.rectangle.t_start + rectangle.duration, q_start, plant,
                     state_publisher)


def _read_urdf(path: str) -> str:
    """The text of the URDF at ``path``; ConfigError when it cannot be read."""
    try:
        return Path(path).read_text(encoding='utf-8')
    except OSError as exc:
        raise ConfigError(f'urdf_path = {path!r}: {exc.strerror}') from None

