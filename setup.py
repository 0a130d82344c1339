"""Setup for the hqp_dmp ament_python package."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'hqp_dmp'

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'bench']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
        ('share/' + PACKAGE + '/config', glob('config/*.yaml')),
        ('share/' + PACKAGE + '/config/scenarios', glob('config/scenarios/*.yaml')),
        ('share/' + PACKAGE + '/config/stacks', glob('config/stacks/*.yaml')),
        ('share/' + PACKAGE + '/launch', glob('launch/*.launch.py')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='hqp_dmp developers',
    maintainer_email='hqp_dmp@example.com',
    description='HQP control of a UR10 with DMP trajectories, MuJoCo bridge and MCAP records.',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'controller = hqp_dmp_ros.controller_node:main',
            'dmp_generator = hqp_dmp_ros.dmp_node:main',
            'sim_bridge = hqp_dmp_ros.sim_bridge_node:main',
            'record = hqp_dmp_ros.recorder:main',
            'hqp-dmp = hqp_dmp.cli:main',
        ],
    },
)
