"""Build script of the apf_bag ament_python package."""
from setuptools import find_packages, setup

package_name = 'apf_bag'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    package_data={package_name: ['py.typed']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml', 'README.md']),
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
            'apf_bag = apf_bag.__main__:main',
        ],
    },
)
