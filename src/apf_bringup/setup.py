"""Build script of the apf_bringup ament_python package."""
from glob import glob

from setuptools import find_packages, setup

package_name = 'apf_bringup'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/launch', glob('launch/*.launch.yaml')),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='APF robotics',
    maintainer_email='dev@apf-robotics.example',
    description=open('package.xml').read().split('<description>')[1].split('</description>')[0],
    license='Apache-2.0',
    # Not tests_require: setuptools >= 80 drops it and colcon then runs 0 tests.
    extras_require={'test': ['pytest']},
    entry_points={
        'console_scripts': [
            'launch = apf_bringup.launch:main',
            'mission_monitor = apf_bringup.mission_monitor:main',
            'robot_container = apf_bringup.robot_container:main',
        ],
    },
)
