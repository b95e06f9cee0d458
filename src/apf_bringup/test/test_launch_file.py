"""The YAML launch-file reader: parsing, substitutions, command lines and refused constructs."""
from __future__ import annotations

import os
import stat
from pathlib import Path

import pytest
from apf_bringup.errors import LaunchFileError
from apf_bringup.launch_file import read_launch_file
from apf_bringup.substitutions import Context, split_command, substitute


@pytest.fixture
def prefix(tmp_path: Path) -> Path:
    """A fake install prefix: package ``pkg`` with executables ``talker`` and ``listener``."""
    root = tmp_path / 'install' / 'pkg'
    (root / 'lib' / 'pkg').mkdir(parents=True)
    (root / 'share' / 'pkg' / 'config').mkdir(parents=True)
    (root / 'share' / 'pkg' / 'config' / 'p.yaml').write_text('talker:\n  ros__parameters: {}\n')
    for exe in ('talker', 'listener'):
        f = root / 'lib' / 'pkg' / exe
        f.write_text('#!/bin/sh\n')
        f.chmod(f.stat().st_mode | stat.S_IXUSR)
    return root


@pytest.fixture
def ctx(prefix: Path) -> Context:
    def resolve(pkg: str) -> str:
        if pkg != 'pkg':
            raise LaunchFileError(f'package {pkg!r} not found')
        return str(prefix)

    return Context(package_prefix=resolve, environ={'HOME_DIR': '/home/r'})


def write(tmp_path: Path, text: str) -> Path:
    f = tmp_path / 'x.launch.yaml'
    f.write_text(text)
    return f


def test_node_command_line(tmp_path: Path, prefix: Path, ctx: Context) -> None:
    f = write(tmp_path, """
launch:
- arg: {name: ns, default: robot1}
- arg: {name: rate, default: '20.0'}
- node:
    pkg: pkg
    exec: talker
    name: my_talker
    namespace: $(var ns)
    param:
    - {from: $(find-pkg-share pkg)/config/p.yaml}
    - {name: rate_hz, value: $(var rate)}
    - {name: enabled, value: true}
    - {name: gains, value: [1.0, 2.5]}
    - {name: label, value: hello}
    remap:
    - {from: chatter, to: /talk}
""")
    plan = read_launch_file(f, {}, ctx)
    (p,) = plan.processes
    exe = str(prefix / 'lib' / 'pkg' / 'talker')
    share = prefix / 'share' / 'pkg'
    assert p.cmd == (exe, '--ros-args', '-r', '__node:=my_talker', '-r', '__ns:=/robot1',
                     '--params-file', f'{share}/config/p.yaml', '-p', 'rate_hz:=20.0',
                     '-p', 'enabled:=true', '-p', 'gains:=[1.0, 2.5]', '-p', 'label:=hello',
                     '-r', 'chatter:=/talk')
    assert p.name == 'my_talker' and p.kind == 'node'
    assert plan.arguments == {'ns': 'robot1', 'rate': '20.0'}


def test_cli_arguments_override_defaults(tmp_path: Path, ctx: Context) -> None:
    f = write(tmp_path, """
launch:
- arg: {name: rate, default: '20.0'}
- node: {pkg: pkg, exec: talker, param: [{name: rate_hz, value: $(var rate)}]}
""")
    plan = read_launch_file(f, {'rate': '5'}, ctx)
    assert plan.processes[0].cmd[-2:] == ('-p', 'rate_hz:=5')
    assert plan.processes[0].name == 'talker'


def test_no_ros_args_without_any(tmp_path: Path, prefix: Path, ctx: Context) -> None:
    f = write(tmp_path, 'launch:\n- node: {pkg: pkg, exec: talker, args: "--fast  -n 3"}\n')
    (p,) = read_launch_file(f, {}, ctx).processes
    assert p.cmd == (str(prefix / 'lib' / 'pkg' / 'talker'), '--fast', '-n', '3')


def test_group_push_namespace_and_scope(tmp_path: Path, ctx: Context) -> None:
    f = write(tmp_path, """
launch:
- let: {name: who, value: outer}
- group:
  - push-ros-namespace: {namespace: robot1}
  - let: {name: who, value: inner}
  - node: {pkg: pkg, exec: talker, name: $(var who)}
  - node: {pkg: pkg, exec: listener, namespace: sub}
  - node: {pkg: pkg, exec: listener, namespace: /abs}
- node: {pkg: pkg, exec: talker, name: $(var who)}
""")
    procs = read_launch_file(f, {}, ctx).processes
    ns = [next(a for a in p.cmd if a.startswith('__ns:=')) if '__ns:=/robot1' in ' '.join(p.cmd)
          or any(a.startswith('__ns:=') for a in p.cmd) else None for p in procs]
    assert ns == ['__ns:=/robot1', '__ns:=/robot1/sub', '__ns:=/abs', None]
    assert [p.name for p in procs] == ['inner', 'listener', 'listener-2', 'outer']


def test_conditions(tmp_path: Path, ctx: Context) -> None:
    f = write(tmp_path, """
launch:
- arg: {name: use_b, default: 'false'}
- node: {pkg: pkg, exec: talker, if: $(var use_b)}
- node: {pkg: pkg, exec: listener, unless: $(var use_b)}
""")
    assert [p.name for p in read_launch_file(f, {}, ctx).processes] == ['listener']
    assert [p.name for p in read_launch_file(f, {'use_b': 'True'}, ctx).processes] == ['talker']
    with pytest.raises(LaunchFileError, match='condition must be true/false'):
        read_launch_file(f, {'use_b': 'maybe'}, ctx)


def test_executable_cmd_keeps_substitutions_whole(tmp_path: Path, ctx: Context) -> None:
    f = write(tmp_path, """
launch:
- arg: {name: world, default: /my worlds/a.yaml}
- executable:
    cmd: python3 -m tool.play --world $(var world) --out=$(env HOME_DIR)/bag -q
    name: player
    env: [{name: FOO, value: $(var world)}]
""")
    (p,) = read_launch_file(f, {}, ctx).processes
    assert p.cmd == ('python3', '-m', 'tool.play', '--world', '/my worlds/a.yaml',
                     '--out=/home/r/bag', '-q')
    assert p.kind == 'executable' and p.name == 'player'
    assert p.env == (('FOO', '/my worlds/a.yaml'),)


def test_substitutions() -> None:
    c = Context(variables={'a': 'x', 'name': 'a'}, launch_file=Path('/d/f.launch.yaml'),
                package_prefix=lambda p: f'/opt/{p}', environ={})
    assert substitute('$(var a)-$(var $(var name))', c) == 'x-x'
    assert substitute('$(find-pkg-share foo)/w', c) == '/opt/foo/share/foo/w'
    assert substitute('$(find-pkg-prefix foo)', c) == '/opt/foo'
    assert substitute('$(env NOPE fallback)', c) == 'fallback'
    assert substitute('$(dirname)', c) == str(Path('/d/f.launch.yaml').resolve().parent)
    assert split_command('a $(var a)b c', c, 'w') == ['a', 'xb', 'c']
    with pytest.raises(LaunchFileError, match=r'\$\(command \.\.\.\) is not supported'):
        substitute('$(command ls)', c)
    with pytest.raises(LaunchFileError, match="'zz' is not set"):
        substitute('$(var zz)', c)
    with pytest.raises(LaunchFileError, match="environment variable 'NOPE' is not set"):
        substitute('$(env NOPE)', c)
    with pytest.raises(LaunchFileError, match='unbalanced'):
        substitute('$(var a', c)


@pytest.mark.parametrize(('text', 'message'), [
    ('launch:\n- include: {file: other.launch.yaml}\n', '`include` is not supported'),
    ('launch:\n- set_env: {name: A, value: b}\n', '`set_env` is not supported'),
    ('launch:\n- node: {pkg: pkg, exec: talker, respawn: true}\n',
     r"attribute\(s\) \['respawn'\] not supported"),
    ('launch:\n- executable: {cmd: ls, shell: true}\n', r"\['shell'\] not supported"),
    ('launch:\n- node: {pkg: pkg, exec: talker, param: [{name: g, param: []}]}\n',
     'nested parameter groups are not supported'),
    ('launch:\n- node: {pkg: pkg, exec: nothere}\n', "executable 'nothere' of package 'pkg'"),
    ('launch:\n- node: {pkg: other, exec: talker}\n', "package 'other' not found"),
    ('launch:\n- node: {pkg: pkg, exec: talker, param: [{from: /no/such.yaml}]}\n',
     'parameters file /no/such.yaml does not exist'),
    ('launch:\n- arg: {name: port}\n', "argument 'port' has no default: pass port:=VALUE"),
    ('launch:\n- node: {pkg: pkg}\n', '`node` needs `exec`'),
    ('launch:\n- node: {pkg: pkg, exec: talker, output: loud}\n', 'output must be one of'),
    ('nodes: []\n', 'one key `launch`'),
])
def test_refused_constructs(tmp_path: Path, ctx: Context, text: str, message: str) -> None:
    with pytest.raises(LaunchFileError, match=message):
        read_launch_file(write(tmp_path, text), {}, ctx)


def test_unknown_cli_argument(tmp_path: Path, ctx: Context) -> None:
    f = write(tmp_path, 'launch:\n- arg: {name: world, default: a}\n')
    with pytest.raises(LaunchFileError, match=r"unknown launch argument\(s\) \['wrold'\]"):
        read_launch_file(f, {'wrold': 'b'}, ctx)


def test_shipped_launch_files_parse(monkeypatch: pytest.MonkeyPatch) -> None:
    """Every launch file of the package reads with the installed workspace (all nodes exist)."""
    from apf_bringup.substitutions import ament_package_prefix

    share = Path(__file__).resolve().parents[1] / 'launch'
    files = sorted(share.glob('*.launch.yaml'))
    assert {f.name for f in files} >= {'robot.launch.yaml', 'sim.launch.yaml',
                                       'replay.launch.yaml'}
    try:
        ament_package_prefix('apf_bringup')
    except LaunchFileError:
        pytest.skip('apf_bringup is not built into the ament index')
    required = {'robot.launch.yaml': {'port': '/dev/null'},
                'replay.launch.yaml': {'bag': os.devnull}}
    for f in files:
        plan = read_launch_file(f, required.get(f.name, {}), Context())
        assert plan.processes, f.name
        for p in plan.processes:
            assert p.cmd[0], f.name


def test_sim_namespace_reaches_every_node() -> None:
    """namespace:=robot1 puts every node of sim.launch.yaml in /robot1; the mock MCU is no node."""
    from apf_bringup.substitutions import ament_package_prefix

    try:
        ament_package_prefix('apf_bringup')
    except LaunchFileError:
        pytest.skip('apf_bringup is not built into the ament index')
    sim = Path(__file__).resolve().parents[1] / 'launch' / 'sim.launch.yaml'
    plan = read_launch_file(sim, {'namespace': 'robot1', 'method': 'sun'}, Context())
    nodes = [p for p in plan.processes if p.kind == 'node']
    assert [p.name for p in nodes] == ['fake_camera_node', 'detector_node', 'planner_node',
                                       'driver_node']
    for p in nodes:
        assert '__ns:=/robot1' in p.cmd, p.cmd
        if '-p' in p.cmd:
            assert p.cmd.index('--params-file') < p.cmd.index('-p'), 'files first, inline last'
    planner = next(p for p in nodes if p.name == 'planner_node')
    assert 'method:=sun' in planner.cmd
    (mcu,) = [p for p in plan.processes if p.kind == 'executable']
    assert mcu.name == 'mock_mcu' and '--ros-args' not in mcu.cmd


def test_empty_string_parameter_stays_a_string(tmp_path: Path, ctx: Context) -> None:
    f = write(tmp_path, """
launch:
- arg: {name: token, default: ''}
- node: {pkg: pkg, exec: talker, param: [{name: token, value: $(var token)}]}
""")
    assert read_launch_file(f, {}, ctx).processes[0].cmd[-2:] == ('-p', "token:=''")
    assert read_launch_file(f, {'token': 's3'}, ctx).processes[0].cmd[-2:] == ('-p', 'token:=s3')


# --- hostile input (issue 18): strict keys, bounded sizes, one-line errors ----------------------

@pytest.mark.parametrize(('text', 'message'), [
    ('launch:\n- node: {pkg: pkg, exec: talker, parm: []}\n',
     r"\['parm'\] not supported by this runner \(did you mean param\?\)"),
    ('launch:\n- nod: {pkg: pkg, exec: talker}\n', r'`nod` is not supported .*did you mean node\?'),
    ('launch:\n- executable: {cmd: ls, nmae: x}\n', r'did you mean name\?'),
    ('launch:\n- arg: {name: a, defualt: x}\n', r'did you mean default\?'),
    ('launch:\n- group: {children: [], iff: x}\n', r'did you mean if\?'),
    ('launch:\n- a: &x [1]\n- b: *x\n', r'aliases \(\*x\) are not supported'),
    ('launch: [1]\nlaunch: [2]\n', 'duplicate key'),
])
def test_unknown_keys_name_the_nearest(tmp_path: Path, ctx: Context, text: str,
                                       message: str) -> None:
    with pytest.raises(LaunchFileError, match=message):
        read_launch_file(write(tmp_path, text), {}, ctx)


def test_unknown_cli_argument_names_the_nearest(tmp_path: Path, ctx: Context) -> None:
    f = write(tmp_path, 'launch:\n- arg: {name: world, default: a}\n')
    with pytest.raises(LaunchFileError, match=r"\['wrold'\] \(did you mean world\?\)"):
        read_launch_file(f, {'wrold': 'b'}, ctx)


@pytest.mark.parametrize('data', [b'\x00\x01\x02launch', b'launch:\n- arg: {name: \xff\xfe}\n',
                                  bytes(range(256)) * 4])
def test_binary_launch_file_is_one_line(tmp_path: Path, ctx: Context, data: bytes) -> None:
    f = tmp_path / 'bin.launch.yaml'
    f.write_bytes(data)
    with pytest.raises(LaunchFileError) as err:
        read_launch_file(f, {}, ctx)
    assert '\n' not in str(err.value) and ('binary' in str(err.value)
                                           or 'not UTF-8' in str(err.value)), err.value


def test_huge_launch_file_is_refused_by_size(tmp_path: Path, ctx: Context) -> None:
    f = write(tmp_path, 'launch:\n- executable: {cmd: "echo ' + 'x' * 1_000_000 + '"}\n')
    with pytest.raises(LaunchFileError, match='larger than the limit'):
        read_launch_file(f, {}, ctx)


def test_word_longer_than_the_kernel_allows_is_refused(tmp_path: Path, ctx: Context) -> None:
    # Below the file bound, above Linux's MAX_ARG_STRLEN: shlex took minutes on such a word.
    f = write(tmp_path, 'launch:\n- executable: {cmd: "echo ' + 'x' * 200_000 + '"}\n')
    with pytest.raises(LaunchFileError, match='longer than 131072 characters'):
        read_launch_file(f, {}, ctx)


def test_long_word_below_the_bound_is_kept_whole(tmp_path: Path, ctx: Context) -> None:
    word = 'y' * 100_000
    f = write(tmp_path, f'launch:\n- executable: {{cmd: "echo \'{word}\' z"}}\n')
    assert read_launch_file(f, {}, ctx).processes[0].cmd == ('echo', word, 'z')


def test_nested_substitutions_are_bounded() -> None:
    c = Context(variables={'a': 'x'}, package_prefix=lambda p: p)
    assert substitute('$(var $(var $(var a)))', Context(variables={'a': 'b', 'b': 'c', 'c': 'd'})) \
        == 'd'
    with pytest.raises(LaunchFileError, match='nested deeper than'):
        substitute('$(var ' * 20 + 'a' + ')' * 20, c)


@pytest.mark.parametrize(('text', 'message'), [
    ('talker:\n  ros_parameters: {rate_hz: 1.0}\n',
     r'ros_parameters.rate_hz: not a node name .*|ros_parameters: .*did you mean ros__parameters'),
    ('talker:\n  ros__parameters: [1, 2]\n', 'expected a mapping of parameters'),
    ('- 1\n- 2\n', 'expected a mapping of node names'),
    ('talker: {}\n', 'expected a mapping of node names'),
    ('a: &x {ros__parameters: {}}\nb: *x\n', 'aliases'),
])
def test_bad_params_file_is_one_line(tmp_path: Path, ctx: Context, text: str,
                                     message: str) -> None:
    params = tmp_path / 'p.yaml'
    params.write_text(text)
    f = write(tmp_path, f'launch:\n- node: {{pkg: pkg, exec: talker, param: [{{from: {params}}}]}}'
                        '\n')
    with pytest.raises(LaunchFileError, match=message) as err:
        read_launch_file(f, {}, ctx)
    assert '\n' not in str(err.value)


def test_binary_params_file_is_one_line(tmp_path: Path, ctx: Context) -> None:
    params = tmp_path / 'p.yaml'
    params.write_bytes(b'\x89PNG\r\n\x1a\n\x00\x00')
    f = write(tmp_path, f'launch:\n- node: {{pkg: pkg, exec: talker, param: [{{from: {params}}}]}}'
                        '\n')
    with pytest.raises(LaunchFileError, match='binary content'):
        read_launch_file(f, {}, ctx)


def test_namespaced_params_file_is_accepted(tmp_path: Path, ctx: Context) -> None:
    params = tmp_path / 'p.yaml'
    params.write_text('/robot1:\n  talker:\n    ros__parameters: {a: 1}\n/**/listener:\n'
                      '  ros__parameters: {b: 2}\n')
    f = write(tmp_path, f'launch:\n- node: {{pkg: pkg, exec: talker, param: [{{from: {params}}}]}}'
                        '\n')
    assert str(params) in read_launch_file(f, {}, ctx).processes[0].cmd


def test_shipped_params_files_apply_in_any_namespace() -> None:
    """Every node section of a shipped params file is keyed ``/**/<node>``.

    rcl matches a bare ``detector_node:`` key only against the node's full name, so under
    ``namespace:=robot1`` (``/robot1/detector_node``) a bare key is silently ignored and the node
    runs on its built-in defaults.
    """
    import yaml

    src = Path(__file__).resolve().parents[2]
    files = sorted(src.glob('*/config/*.yaml'))
    checked = 0
    for f in files:
        doc = yaml.safe_load(f.read_text())
        if not isinstance(doc, dict):
            continue
        for key, value in doc.items():
            if isinstance(value, dict) and 'ros__parameters' in value:
                checked += 1
                assert str(key).startswith('/**'), f'{f}: section {key!r} needs the /**/ prefix'
    assert checked >= 7, checked
