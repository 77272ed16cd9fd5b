"""Start-up with bad input: every node prints one line naming the problem and exits 1."""

import os
import subprocess
import sys

import pytest

pytestmark = pytest.mark.unit

NODES = {'adept_sim': 'adept_sim.sim_node', 'nac_controller': 'adept_nac.controller_node',
         'ft_sensor': 'adept_sim.ft_sensor_node'}


def start(module: str, *ros_args, tmp_path) -> tuple:
    env = dict(os.environ, ROS_DOMAIN_ID='97', ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    done = subprocess.run([sys.executable, '-m', module, '--ros-args', *map(str, ros_args)],
                          capture_output=True, text=True, timeout=60, env=env, cwd=tmp_path)
    lines = [line for line in (done.stdout + done.stderr).splitlines()
             if line.strip() and not line.startswith('pybullet build time')]
    return done.returncode, lines


@pytest.mark.parametrize('content, expected', [
    ('a: [b\n', 'YAML error at line 2'),
    ('nac_controller:\n  kp: 3\n', 'expected "<node name or /**>: ros__parameters'),
])
@pytest.mark.parametrize('name', sorted(NODES))
def test_a_broken_parameter_file_is_one_line(tmp_path, name, content, expected):
    path = tmp_path / 'bad.yaml'
    path.write_text(content)
    code, lines = start(NODES[name], '--params-file', path, tmp_path=tmp_path)
    assert code == 1 and len(lines) == 1, lines
    assert lines[0].startswith(f'{name}: cannot start: parameter file {path}') \
        and expected in lines[0]


@pytest.mark.parametrize('name, args, expected', [
    ('adept_sim', ('-p', 'dt_s:=-1.0'), 'dt_s out of range'),
    ('adept_sim', ('-p', 'clock_mode:=warp'), 'clock_mode must be one of'),
    ('nac_controller', ('-p', 'kp:=[1.0,2.0]'), 'kp needs 4 values, got 2'),
    ('nac_controller', ('--params-file', '/nonexistent/p.yaml'), 'No such file'),
    ('nac_controller', ('-p', 'b_vir:=[150.0,150.0,372.0,20.0]'),
     'k_vir and b_vir make the NAC model diverge at 1 ms cycles'),
    ('nac_controller', ('-p', 'kd:=[390.0,160.0,43000.0,1.4]'),
     'kp and kd make the joint servo diverge at 1 ms cycles'),
    ('ft_sensor', ('-p', 'qos_overrides./joint_states.subscription.reliability:=sometimes'),
     'qos_overrides./joint_states.subscription.reliability must be one of best_effort, '
     "reliable, system_default, best_available; got 'sometimes'"),
    ('nac_controller', ('-p', 'qos_overrides./ft_sensor/wrench.subscription.reliability:=7'),
     'qos_overrides./ft_sensor/wrench.subscription.reliability'),
])
def test_a_bad_start_up_value_is_one_line(tmp_path, name, args, expected):
    code, lines = start(NODES[name], *args, tmp_path=tmp_path)
    assert code == 1 and len(lines) == 1, lines
    assert lines[0].startswith(f'{name}: cannot start: ') and expected in lines[0]


def test_bringup_refuses_no_intra_process_without_single_process(capsys):
    from assembly_rigs.bringup import parse_args
    with pytest.raises(SystemExit) as raised:
        parse_args(['--no-intra-process'])
    assert raised.value.code == 2
    assert '--no-intra-process applies to --single-process only' in capsys.readouterr().err
    args = parse_args(['--single-process', '--no-intra-process'])
    assert args.single_process and args.no_intra_process
