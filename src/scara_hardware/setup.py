from glob import glob

from setuptools import find_packages, setup

package_name = 'scara_hardware'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    extras_require={'test': ['pytest']},
    maintainer='vsfuzzy developers',
    maintainer_email='dev@vsfuzzy.invalid',
    description='The hardware interface of the SCARA: the hardware bridge node, the drive rules '
    '(Drive, DriveSafety, the command watchdog) and the backend interface every bus '
    'implements.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'hardware_bridge = scara_hardware.entry:hardware_bridge',
        ],
    },
)
