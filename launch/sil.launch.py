"""SIL launch for ROS 2 Jazzy: plant, controller and (optionally) the bag recorder.

    ros2 launch quad_rbf_ipid sil.launch.py
    ros2 launch quad_rbf_ipid sil.launch.py profile:=/path/to/tuned.yaml variant:=pid mode:=realtime
    ros2 launch quad_rbf_ipid sil.launch.py record:=false

Arguments: ``profile`` (ROS parameter YAML with controller:/plant: sections;
default: the package's config/paper.yaml), ``variant`` (controller law),
``mode`` (lockstep | realtime), ``record`` (start the recorder), ``output_dir``
(recorder output folder).  The plant waits for ``wait_for_subscribers`` odom
subscriptions before step 0: 2 with the recorder, 1 without.  When the plant
finishes, the whole launch is shut down (the controller and recorder get
SIGINT and exit cleanly).  `quadsil run` (sim_node.rig.sil) does the same without
the launch system.  Unless you set FASTRTPS_DEFAULT_PROFILES_FILE yourself, the
plant, controller and recorder replace the package's config/fastdds_*.xml set here
with the rig's UDP-only profile (the same 2 s participant lease, no shared memory:
quad_rbf_ipid.dds_transport, doc/scheduling.md).

If ``ros2 launch`` itself is killed (even with SIGKILL, which gives it no
chance to stop its processes), the nodes do not run on: each is started
through ``python -m sim_node.rig.parent_watch`` (a launch ``prefix``), which sets
the Linux parent-death signal to SIGINT and then execs the node, so the nodes
stop as on Ctrl-C and the recorder closes its bag.  That is as far as ROS
allows: launch has no parent-death option of its own, and a process started
by something else (a component container, a remote machine) is not covered.
"""

import os
import sys

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, EmitEvent, RegisterEventHandler, SetEnvironmentVariable
from launch.conditions import IfCondition
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown
from launch.substitutions import LaunchConfiguration, PythonExpression
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue

PACKAGE = 'quad_rbf_ipid'


def generate_launch_description():
    default_profile = os.path.join(get_package_share_directory(PACKAGE), 'config', 'paper.yaml')
    profile = LaunchConfiguration('profile')
    variant = LaunchConfiguration('variant')
    mode = LaunchConfiguration('mode')
    record = LaunchConfiguration('record')
    output_dir = LaunchConfiguration('output_dir')

    args = [
        DeclareLaunchArgument('profile', default_value=default_profile,
                              description='parameter YAML (controller: and plant: sections)'),
        DeclareLaunchArgument('variant', default_value='proposed',
                              description='proposed | pid | ipid | ipid_rbf | robust_unfiltered'),
        DeclareLaunchArgument('mode', default_value='lockstep', description='lockstep | realtime'),
        DeclareLaunchArgument('record', default_value='true', description='start the bag recorder'),
        DeclareLaunchArgument('output_dir', default_value='runs/{stamp}-launch/bag',
                              description='bag directory to create ({stamp} = start time; must not exist)'),
    ]

    # end with ros2 launch, even if it is SIGKILLed (sim_node.rig.parent_watch: PR_SET_PDEATHSIG + exec)
    follow_parent = f'{sys.executable} -m sim_node.rig.parent_watch --parent {os.getpid()} --signal INT --'

    # short Fast DDS participant lease (config/fastdds_sil.xml): a killed node must not stall the
    # others for 20 s; the recorder's readers over UDP only (config/fastdds_recorder.xml): a killed
    # recorder must not block the loop's writers.  A profile file of your own
    # (FASTRTPS_DEFAULT_PROFILES_FILE) wins for every node.
    config = os.path.join(get_package_share_directory(PACKAGE), 'config')
    fastdds, fastdds_recorder = (os.path.join(config, f) for f in ('fastdds_sil.xml', 'fastdds_recorder.xml'))
    own_profile = os.environ.get('FASTRTPS_DEFAULT_PROFILES_FILE', '') not in ('', fastdds)
    recorder_env = ({} if own_profile or not os.path.isfile(fastdds_recorder)
                    else {'FASTRTPS_DEFAULT_PROFILES_FILE': fastdds_recorder})

    recorder = Node(
        package=PACKAGE, executable='recorder', name='recorder', output='screen', prefix=follow_parent,
        parameters=[{'output_dir': output_dir, 'profile_path': profile}],
        condition=IfCondition(record), additional_env=recorder_env,
    )
    controller = Node(
        package=PACKAGE, executable='controller', name='controller', output='screen', prefix=follow_parent,
        parameters=[profile, {'variant': variant, 'mode': mode}],
    )
    plant = Node(
        package=PACKAGE, executable='plant', name='plant', output='screen', prefix=follow_parent,
        parameters=[profile, {
            'mode': mode,
            'wait_for_subscribers': ParameterValue(
                PythonExpression(["2 if '", record, "'.lower() == 'true' else 1"]), value_type=int),
            'wait_for_nodes': ParameterValue(
                PythonExpression(["'recorder' if '", record, "'.lower() == 'true' else ''"]), value_type=str),
        }],
    )
    # the plant is the scenario: when it exits, stop everything else
    stop_all = RegisterEventHandler(OnProcessExit(
        target_action=plant, on_exit=[EmitEvent(event=Shutdown(reason='plant finished'))]))

    env = ([] if own_profile or not os.path.isfile(fastdds)
           else [SetEnvironmentVariable('FASTRTPS_DEFAULT_PROFILES_FILE', fastdds)])

    return LaunchDescription([*args, *env, recorder, controller, plant, stop_all])
