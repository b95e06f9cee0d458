"""Build script of the apf_common ament_python package."""
from glob import glob

from setuptools import find_packages, setup

package_name = 'apf_common'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/worlds', glob('worlds/*.yaml')),
    ],
    package_data={package_name: ['py.typed']},
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='APF robotics',
    maintainer_email='dev@apf-robotics.example',
    description=open('package.xml').read().split('<description>')[1].split('</description>')[0],
    license='Apache-2.0',
    # Not tests_require: setuptools >= 80 drops it and colcon then runs 0 tests.
    extras_require={'test': ['pytest']},
)
