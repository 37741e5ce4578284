"""The graph defined once: the plan, the launch file and anat_experiment's choices."""

from __future__ import annotations

import sys
import types
from importlib import metadata
from pathlib import Path

import numpy as np
import pytest
import yaml

from anat_bringup.graph import (
    CONTROLLER,
    IK,
    LAYOUTS,
    MARKERS,
    MARKERS_NODE,
    NODES,
    PLANT,
    STATE_PUBLISHER,
    STATE_PUBLISHER_NODE,
    TRAJECTORY,
    plan_graph,
    process_groups,
)
from anat_description.errors import ConfigError, UnreachableTarget
from anat_description.model import default_urdf_path
from anat_trajectory.rectangle import Rectangle

LAUNCH = Path(__file__).resolve().parents[1] / 'launch' / 'anat_experiment.launch.py'
#: A rectangle outside the conservative reach check, whose start corner is reachable.
WIDE = {'center': [0.58, 0.05, 0.25]}



def params_file(tmp_path: Path, trajectory: dict, **nodes: dict) -> Path:
    """A ROS parameters file with the trajectory's and other nodes' parameters."""
    data = {'/**/anat_rectangle_trajectory': {'ros__parameters': trajectory}}
    data.update({f'/**/{name}': {'ros__parameters': p} for name, p in nodes.items()})
    path = tmp_path / 'params.yaml'
    path.write_text(yaml.safe_dump(data))
    return path


def test_plan_solves_the_start_on_the_rectangle(anat):
    """The plant starts where the tool sits on the start corner, at rest."""
    plan = plan_graph('lockstep')
    q = np.array(plan.q_start)
    corner = plan.config(TRAJECTORY).rectangle
    x = anat.tool_position(anat.model.createData(), q)
    np.testing.assert_allclose(x, Rectangle(corner).corners[0], atol=1e-9)
    assert plan.overrides[PLANT]['initial_positions'] == list(plan.q_start)
    model = anat.model
    assert np.all(q >= model.lowerPositionLimit) and np.all(q <= model.upperPositionLimit)


def test_plan_sets_mode_rate_and_clock_per_node():
    """Lockstep: the plant on the wall clock, the others on /clock; rate and laps applied."""
    plan = plan_graph('lockstep', rate=500.0, laps=3, recorders=1)
    assert plan.values[PLANT]['mode'] == plan.values[CONTROLLER]['mode'] == 'lockstep'
    assert plan.values[CONTROLLER]['rate'] == plan.values[TRAJECTORY]['rate'] == 500.0
    assert plan.values[TRAJECTORY]['laps'] == 3
    assert plan.values[TRAJECTORY]['wait_for_subscribers'] == 2
    assert plan.overrides[PLANT]['use_sim_time'] is False
    assert plan.overrides[CONTROLLER]['use_sim_time'] is True
    assert plan.motion_s == pytest.approx(1.0 + 3 * 8.0)
    assert plan_graph('realtime').overrides[CONTROLLER]['use_sim_time'] is False


def test_plan_reads_the_users_file_and_keeps_their_start(tmp_path):
    """The file's rate, laps and initial_positions are the run's."""
    q0 = [0.2, 0.5, -0.5, -0.5, -0.5]
    path = params_file(tmp_path, {'laps': 2}, anat_controller={'rate': 250.0},
                       anat_mock_plant={'initial_positions': q0})
    plan = plan_graph('lockstep', params_file=path)
    assert plan.rate == 250.0 and plan.laps == 2 and plan.q_start == tuple(q0)
    assert 'initial_positions' not in plan.overrides[PLANT]


def test_check_reach_false_in_the_file_is_honoured(tmp_path):
    """A rectangle past the reach check is refused, unless the file says check_reach: false."""
    with pytest.raises(UnreachableTarget, match='rectangle corner'):
        plan_graph('lockstep', params_file=params_file(tmp_path, WIDE))
    plan = plan_graph('lockstep', params_file=params_file(tmp_path, {**WIDE,
                                                                     'check_reach': False}))
    assert plan.config(TRAJECTORY).check_reach is False and len(plan.q_start) == 5


def test_plan_refuses_bad_choices():
    """A bad mode, rate or lap count is refused with the reason."""
    with pytest.raises(ConfigError, match="mode 'fast' must be one of"):
        plan_graph('fast')
    with pytest.raises(ConfigError, match='rate = 0.0 must be within'):
        plan_graph('lockstep', rate=0.0)
    with pytest.raises(ConfigError, match='laps = 0 must be >= 1'):
        plan_graph('lockstep', laps=0)


class _Config:
    """Stands in for launch.substitutions.LaunchConfiguration."""

    def __init__(self, name: str) -> None:
        self.name = name

    def perform(self, context: dict) -> str:
        return context[self.name]


def launch_nodes(monkeypatch, arguments: dict) -> list[dict]:
    """Run the launch file against stand-ins of launch, launch_ros and ament_index.

    ``launch`` is not installable from PyPI; the stand-ins record what the file asks
    for, so the test sees the Node actions a real ``ros2 launch`` would start.
    """
    made: list[dict] = []
    modules = {name: types.ModuleType(name) for name in (
        'launch', 'launch.actions', 'launch.substitutions', 'launch_ros',
        'launch_ros.actions', 'ament_index_python', 'ament_index_python.packages')}
    modules['launch'].LaunchDescription = list
    modules['launch.actions'].DeclareLaunchArgument = (
        lambda name, default_value, description: ('arg', name, default_value))
    modules['launch.actions'].OpaqueFunction = lambda function: ('opaque', function)
    modules['launch.substitutions'].LaunchConfiguration = _Config
    modules['launch_ros.actions'].Node = lambda **kwargs: made.append(kwargs) or kwargs
    modules['ament_index_python.packages'].get_package_share_directory = (
        lambda package: f'/share/{package}')
    for name, module in modules.items():
        monkeypatch.setitem(sys.modules, name, module)
    namespace: dict = {}
    exec(compile(LAUNCH.read_text(), str(LAUNCH), 'exec'), namespace)
    description = namespace['generate_launch_description']()
    defaults = {item[1]: item[2] for item in description if item[0] == 'arg'}
    opaque = next(item[1] for item in description if item[0] == 'opaque')
    opaque({**defaults, **arguments})
    return made


def test_launch_file_starts_the_plan_of_anat_experiment(monkeypatch, tmp_path):
    """The launch file starts the four nodes and the state publisher, as anat_experiment.

    The plant at anat_experiment's start state; the state publisher with the robot's
    namespace as its frame_prefix.
    """
    path = params_file(tmp_path, {'lap_duration': 4.0})
    nodes = launch_nodes(monkeypatch, {'mode': 'lockstep', 'namespace': '/anat1',
                                       'params_file': str(path), 'layout': 'processes',
                                       'executor': 'single', 'loop_priority': '0'})
    graph_nodes = (*NODES, STATE_PUBLISHER_NODE, MARKERS_NODE)
    assert [n['name'] for n in nodes] == [n.name for n in graph_nodes]
    assert all(n['arguments'] == ['--executor', 'single'] for n in nodes)
    experiment = plan_graph('lockstep', namespace='/anat1', params_file=path, recorders=1)
    assert nodes[-2]['parameters'][2] == {'use_sim_time': True, 'frame_prefix': 'anat1/'}
    for launched, node in zip(nodes, graph_nodes, strict=True):
        scripts = [ep.name for ep in metadata.distribution(node.package).entry_points
                   if ep.group == 'console_scripts']
        assert launched['executable'] in scripts
        shipped, user, graph = launched['parameters']
        assert shipped == f'/share/{node.package}/config/{node.name}.yaml'
        assert user == str(path)
        assert launched['namespace'] == '/anat1'
        assert launched['remappings'] == [('/clock', '/anat1/clock')]
        # The graph's own settings are anat_experiment's, but for its recorder.
        wanted = dict(experiment.overrides[node.name])
        if node.name == TRAJECTORY:
            wanted['wait_for_subscribers'] = 1
        assert graph == wanted
    plant = nodes[0]['parameters'][2]
    assert plant['initial_positions'] == experiment.overrides[PLANT]['initial_positions']
    assert nodes[3]['parameters'][2]['wait_for_subscribers'] == 1  # no recorder here


def test_launch_defaults_are_realtime_composed_without_a_file(monkeypatch):
    """Without arguments: real time, composed, EventsExecutor, the loop at FIFO 50.

    Two anat_graph processes, the loop (plant, controller) and the reference pipeline
    (IK, trajectory); neither has a 'name' (it would rename every node in it). Each
    gets its nodes' shipped configs and the graph's per-node settings as a file keyed
    by node name.
    """
    loop, reference, world = launch_nodes(monkeypatch, {})
    scripts = [ep.name for ep in metadata.distribution('anat_bringup').entry_points
               if ep.group == 'console_scripts']
    assert 'anat_graph' in scripts
    assert world['arguments'][:2] == ['--nodes', f'{STATE_PUBLISHER},{MARKERS}']
    for entry in (loop, reference, world):
        assert entry['package'] == 'anat_bringup' and entry['executable'] == 'anat_graph'
        assert 'name' not in entry and entry['remappings'] == []
    assert loop['arguments'] == ['--nodes', f'{PLANT},{CONTROLLER}', '--executor', 'events',
                                 '--priority', '50']
    assert reference['arguments'] == ['--nodes', f'{IK},{TRAJECTORY}', '--executor', 'events']
    assert loop['parameters'][:2] == [f'/share/{n.package}/config/{n.name}.yaml'
                                      for n in NODES[:2]]
    generated = loop['parameters'][-1]
    assert reference['parameters'][-1] == generated
    try:
        settings = yaml.safe_load(Path(generated).read_text())
    finally:
        Path(generated).unlink()
    assert settings == plan_graph('realtime').parameter_file()
    assert settings[f'/**/{PLANT}']['ros__parameters']['mode'] == 'realtime'


def test_launch_can_start_ros_robot_state_publisher_or_none(monkeypatch):
    """state_publisher:=robot_state_publisher: ROS's node with the same parameters.

    Its robot_description is the URDF text the graph runs (the shipped one), and its
    other parameters are anat_state_publisher's, so topics and frames are the same;
    state_publisher:=none starts no state publisher, and another value is refused.
    """
    *graph, markers, real = launch_nodes(
        monkeypatch, {'state_publisher': 'robot_state_publisher', 'namespace': 'anat2'})
    assert (markers['package'], markers['executable']) == ('anat_viz', MARKERS)
    assert all(n['package'] != 'anat_viz' for n in graph)
    assert (real['package'], real['executable']) == ('robot_state_publisher',
                                                     'robot_state_publisher')
    (parameters,) = real['parameters']
    assert parameters == {'robot_description': default_urdf_path().read_text(encoding='utf-8'),
                          'publish_frequency': 20.0, 'ignore_timestamp': False,
                          'frame_prefix': 'anat2/', 'use_sim_time': False}
    assert real['namespace'] == '/anat2'
    assert [n['package'] for n in launch_nodes(monkeypatch, {'state_publisher': 'none'})] == [
        'anat_bringup', 'anat_bringup', 'anat_viz']
    with pytest.raises(ValueError, match='state_publisher:=rsp must be one of'):
        launch_nodes(monkeypatch, {'state_publisher': 'rsp'})


def test_the_loop_is_real_time_only_in_real_time():
    """Lockstep has no deadline: the loop's SCHED_FIFO priority is 0 there."""
    assert plan_graph('realtime').loop_priority(50) == 50
    assert plan_graph('lockstep').loop_priority(50) == 0


def test_process_groups_of_each_layout():
    """composed: loop | reference pipeline; one_process: all; processes: one each."""
    names = {layout: [[n.name for n in g.nodes] for g in process_groups(layout)]
             for layout in LAYOUTS}
    assert names['composed'] == [[PLANT, CONTROLLER], [IK, TRAJECTORY]]
    assert names['one_process'] == [[PLANT, CONTROLLER, IK, TRAJECTORY]]
    assert names['processes'] == [[PLANT], [CONTROLLER], [IK], [TRAJECTORY]]
    loop, reference = process_groups('composed')
    assert loop.command() == ('anat_bringup.graph_cli', ['--nodes', f'{PLANT},{CONTROLLER}'])
    assert loop.options('single', 50) == ['--executor', 'single', '--priority', '50']
    assert reference.options('single', 50) == ['--executor', 'single']  # not the loop
    assert process_groups('processes')[2].command() == ('anat_control.ik_node', [])
    viz = plan_graph('realtime').viz_nodes
    assert [n.name for n in viz] == [STATE_PUBLISHER, MARKERS]
    *_, world = process_groups('composed', viz=viz)
    assert (world.name, world.nodes) == ('anat_viz', viz) and not world.runs_loop
    assert world.options('events', 50, viz_nice=10) == ['--executor', 'events', '--nice', '10']
    assert loop.options('events', 50, viz_nice=10) == ['--executor', 'events', '--priority',
                                                        '50']
    assert [g.name for g in process_groups('processes', viz=viz)][-2:] == [STATE_PUBLISHER,
                                                                             MARKERS]
    assert [n.name for n in plan_graph('realtime', state_publisher=False).viz_nodes] == [
        MARKERS]


def test_composed_layout_needs_the_generated_file():
    """The composed entry refuses to be built without the per-node settings file."""
    with pytest.raises(ConfigError, match='the composed layout needs generated_file'):
        plan_graph('realtime').launch_entries(lambda p, n: '', layout='composed')
    with pytest.raises(ConfigError, match=r"layout 'one' must be one of \['composed', "):
        plan_graph('realtime').launch_entries(lambda p, n: '', layout='one')
