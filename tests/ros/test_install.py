"""Installed, not only editable: the packages run from a plain install, from any folder.

The core is installed with a non-editable ``pip install`` into one temporary prefix and
``vocaltract_ros`` is built with ``colcon build`` without ``--symlink-install`` into another;
the repository's own editable core and symlinked ROS package are taken out of the paths. From
an unrelated working directory the installed simulator then starts and publishes, reading its
model data from the installed core (its log names the command basis it loaded), and the
installed launch file's ``config_dir`` default is the installed share directory. The installed
core caches its compiled kernels in the user's cache (``$XDG_CACHE_HOME/vocaltract/numba``,
here a temporary folder), outside the install, says so when it compiles, and compiles a
kernel once. launch and
launch_ros are not on PyPI, so the launch file is evaluated with stand-ins that record the
arguments of its actions.
"""

import os
import re
import shutil
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from ros_helpers import Collector, TIMEOUT, wait_for
from vocaltract_msgs.msg import ArticulatorState

ROOT = Path(__file__).resolve().parents[2]
#: Longest wait for the installed simulator's first message [s]: it compiles the model's
#: numba kernels into a cold cache first (30-60 s, longer on a loaded machine).
START_TIMEOUT_S = 300.0

#: Evaluates the installed launch file with recording stand-ins for launch/launch_ros and
#: prints the default of its config_dir argument.
LAUNCH_PROBE = """
import importlib.util, sys, types
class Recorded:
    def __init__(self, *args, **kwargs):
        self.args, self.kwargs = args, kwargs
modules = {'launch': ['LaunchDescription'], 'launch.actions': ['DeclareLaunchArgument',
           'OpaqueFunction'], 'launch.substitutions': ['LaunchConfiguration'],
           'launch_ros': [], 'launch_ros.actions': ['Node']}
for name, classes in modules.items():
    module = types.ModuleType(name)
    for cls in classes:
        setattr(module, cls, type(cls, (Recorded,), {}))
    sys.modules[name] = module
spec = importlib.util.spec_from_file_location('launch_file', sys.argv[1])
launch_file = importlib.util.module_from_spec(spec)
spec.loader.exec_module(launch_file)
description = launch_file.generate_launch_description()
for action in description.args[0]:
    if action.args and action.args[0] == 'config_dir':
        print(action.kwargs['default_value'])
"""


def _without(paths, unwanted):
    return os.pathsep.join(p for p in paths.split(os.pathsep)
                           if p and not any(p.startswith(str(u)) for u in unwanted))


@pytest.fixture(scope='module')
def installed(tmp_path_factory):
    """(environment, install folder, core folder) of the plain installs."""
    base = tmp_path_factory.mktemp('installed')
    # pip builds in the source folder: build from a copy (its _config/_data links point two
    # folders up, to config/ and data/, copied beside it), so the checkout stays as it is.
    source = base / 'source'
    shutil.copytree(ROOT / 'packages' / 'vocaltract', source / 'packages' / 'vocaltract',
                    symlinks=True, ignore=shutil.ignore_patterns('__pycache__', '*.egg-info',
                                                                 'build'))
    for folder in ('config', 'data'):
        shutil.copytree(ROOT / folder, source / folder)
    for name in ('LICENSE', 'NOTICE'):          # the package's links to them point up here
        shutil.copy(ROOT / name, source / name)
    core = base / 'core'
    subprocess.run([sys.executable, '-m', 'pip', 'install', '--no-deps', '--no-build-isolation',
                    '--disable-pip-version-check', '-q', '--target', str(core),
                    str(source / 'packages' / 'vocaltract')], check=True, capture_output=True,
                   text=True, timeout=300)
    install = base / 'install'
    subprocess.run(['colcon', '--log-base', str(base / 'log'), 'build', '--packages-select',
                    'vocaltract_ros', '--base-paths', str(ROOT / 'packages' / 'vocaltract_ros'),
                    '--build-base', str(base / 'build'), '--install-base', str(install),
                    '--event-handlers', 'console_direct-'], check=True, capture_output=True,
                   text=True, timeout=300, cwd=base)
    workspace = ROOT / 'ros2_ws'
    unwanted = (workspace / 'install' / 'vocaltract_ros', workspace / 'build' / 'vocaltract_ros')
    env = dict(os.environ)
    site = install / 'vocaltract_ros' / 'lib' / f'python{sys.version_info[0]}.' \
        f'{sys.version_info[1]}' / 'site-packages'
    env['PYTHONPATH'] = os.pathsep.join(
        [str(core), str(site), _without(env.get('PYTHONPATH', ''), unwanted)])
    env['AMENT_PREFIX_PATH'] = os.pathsep.join(
        [str(install / 'vocaltract_ros'), _without(env['AMENT_PREFIX_PATH'], unwanted)])
    for var in ('VOCALTRACT_DATA_DIR', 'VOCALTRACT_CONFIG_DIR', 'NUMBA_CACHE_DIR'):
        env.pop(var, None)
    env['XDG_CACHE_HOME'] = str(base / 'user_cache')
    return env, install, core


def test_the_install_carries_config_and_data_as_files(installed):
    env, install, core = installed
    for rel in ('_config/model.yaml', '_config/fit.yaml', '_config/trajectories/vowels.yaml',
                '_config/acoustics_model.yaml', '_config/tract.yaml',
                '_data/pb_geometry.yaml', '_data/maeda_pb/pb1_spec.json',
                '_data/commands/command_basis_cocontraction.yaml'):
        path = core / 'vocaltract' / rel
        assert path.is_file() and not path.is_symlink(), path
    # every configuration file the core's sources name (CONFIG_DIR / "NAME") is installed
    named = {m.group(1) for source in (ROOT / 'packages' / 'vocaltract' / 'vocaltract').rglob(
        '*.py') for m in re.finditer(r'CONFIG_DIR / "([^"]+)"', source.read_text())}
    assert {'tract.yaml', 'reference_vowels.yaml'} <= named
    for name in named:
        assert (core / 'vocaltract' / '_config' / name).exists(), name
    # the licence: in the core's metadata, its LICENSE and NOTICE the repository's
    info = next(core.glob('vocaltract-*.dist-info'))
    assert 'License: Apache-2.0' in (info / 'METADATA').read_text()
    for name in ('LICENSE', 'NOTICE'):
        installed = next(info.rglob(name))
        assert installed.read_text() == (ROOT / name).read_text(), name
    assert (ROOT / 'LICENSE').read_text().split()[:3] == ['Apache', 'License', 'Version']
    share = install / 'vocaltract_ros' / 'share' / 'vocaltract_ros'
    for rel in ('config/simulator.yaml', 'config/recorder.yaml', 'config/acoustics.yaml',
                'config/fastdds_profiles.xml', 'trajectories/vowels.yaml'):
        assert (share / rel).is_file() and not (share / rel).is_symlink(), rel
    where = subprocess.run([sys.executable, '-c', 'import vocaltract.paths as p, '
                            'vocaltract_ros.share as s; print(p.DATA_DIR); print(s.config_dir())'],
                           env=env, cwd=install.parent, capture_output=True, text=True,
                           check=True)
    data_dir, config_dir = where.stdout.split()
    assert Path(data_dir) == core / 'vocaltract' / '_data'
    assert Path(config_dir) == share / 'config'


#: Compiles one small kernel of the installed core (a cold cache the first time).
SMALL_KERNEL = """
import numpy as np
from vocaltract.physics import muscles
muscles.activation(np.ones(2), np.zeros(2), np.zeros(2), 0.01)
"""


def test_the_install_caches_its_kernels_in_the_users_cache(installed, tmp_path):
    env, _, core = installed
    out = subprocess.run([sys.executable, '-c', 'import numba, vocaltract.numba_cache as c; '
                          'print(c.cache_dir()); print(numba.config.CACHE_DIR)'], env=env,
                         cwd=tmp_path, capture_output=True, text=True, check=True)
    chosen, configured = (Path(p) for p in out.stdout.split())
    assert chosen == configured == Path(env['XDG_CACHE_HOME']) / 'vocaltract' / 'numba'
    assert not chosen.is_relative_to(core)
    # the first process compiles and says so; the second loads what the first cached
    runs = [subprocess.run([sys.executable, '-c', SMALL_KERNEL], env=env, cwd=tmp_path,
                           capture_output=True, text=True, check=True) for _ in range(2)]
    notice = 'vocaltract: compiling the model kernels once'
    assert notice in runs[0].stderr and str(chosen) in runs[0].stderr, runs[0].stderr
    assert notice not in runs[1].stderr, runs[1].stderr
    assert any(chosen.rglob('*.nbi')) and not any(core.rglob('*.nbi'))


def test_installed_simulator_publishes_from_any_folder(installed, make_node, processes,
                                                       tmp_path):
    env, install, core = installed
    probe = Collector(make_node(), ArticulatorState, '/articulator_state')
    exe = install / 'vocaltract_ros' / 'lib' / 'vocaltract_ros' / 'simulator'
    process = processes([str(exe)], env=env, cwd=tmp_path)
    lines = []
    reader = threading.Thread(target=lambda: lines.extend(process.stderr), daemon=True)
    reader.start()
    deadline = time.monotonic() + START_TIMEOUT_S
    while not probe.messages:
        assert process.poll() is None, ''.join(lines)
        assert time.monotonic() < deadline, ''.join(lines)
        time.sleep(0.1)
    probe.wait(5, timeout=TIMEOUT)
    # the node logs its basis after its loop has started: the line may follow the first
    # states (a loaded machine once read stderr before it was written)
    wait_for(lambda: any('command basis:' in line for line in lines), timeout=TIMEOUT,
             what='the command basis line on stderr')
    basis = next(line for line in lines if 'command basis:' in line)
    assert str(core / 'vocaltract' / '_data' / 'commands') in basis


def test_installed_launch_file_defaults_to_the_installed_share(installed, tmp_path):
    env, install, _ = installed
    share = install / 'vocaltract_ros' / 'share' / 'vocaltract_ros'
    out = subprocess.run([sys.executable, '-c', LAUNCH_PROBE,
                          str(share / 'launch' / 'vocaltract.launch.py')], env=env,
                         cwd=tmp_path, capture_output=True, text=True, check=True)
    config_dir = Path(out.stdout.strip())
    assert config_dir == share / 'config'
    assert (config_dir / 'simulator.yaml').is_file()
