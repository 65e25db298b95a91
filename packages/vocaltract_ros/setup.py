"""ament_python package vocaltract_ros: the ROS 2 nodes of the vocaltract model."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'vocaltract_ros'
#: The nodes' parameter files (config/ is a link to the repository's config/ folder).
PARAMETER_FILES = [f'config/{node}.yaml' for node in ('simulator', 'commander', 'recorder',
                                                      'fitter', 'acoustics')]

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', [f'resource/{PACKAGE}']),
        (f'share/{PACKAGE}', ['package.xml']),
        (f'share/{PACKAGE}/launch', ['launch/vocaltract.launch.py']),
        (f'share/{PACKAGE}/config', PARAMETER_FILES + ['config/fastdds_profiles.xml']),
        (f'share/{PACKAGE}/trajectories', sorted(glob('config/trajectories/*.yaml'))),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='vocaltract maintainers',
    maintainer_email='vocaltract@example.com',
    description='ROS 2 nodes of the vocaltract model: simulator, commander, fitter, '
                'acoustics, recorder, bringup and benchmarks.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            f'recorder = {PACKAGE}.recorder:main',
            f'bench_recorder = {PACKAGE}.bench_recorder:main',
            f'commander = {PACKAGE}.commander:main',
            f'simulator = {PACKAGE}.simulator:main',
            f'run_dynamics_experiment = {PACKAGE}.run_experiment:main',
            f'bringup = {PACKAGE}.bringup:main',
            f'bench_pipeline = {PACKAGE}.bench_pipeline:main',
            f'bench_flood = {PACKAGE}.bench_flood:main',
            f'fitter = {PACKAGE}.fitter:main',
            f'fit_to_lambda = {PACKAGE}.fit_bridge:main',
            f'acoustics = {PACKAGE}.acoustics:main',
            f'bag_play = {PACKAGE}.bag_play:main',
            f'compile_kernels = {PACKAGE}.compile_kernels:main',
        ],
    },
)
