from glob import glob

from setuptools import find_packages, setup

package_name = 'scara_cia402'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml') + glob('config/*.eds')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    extras_require={'test': ['pytest']},
    maintainer='vsfuzzy developers',
    maintainer_email='dev@vsfuzzy.invalid',
    description='CiA 402 servo drives over CANopen: the drive profile (pure), the bus '
    "description, the master and the bridge's backend 'canopen', the drives' EDS.",
    license='Apache-2.0',
    entry_points={
        # The bridge's backends (scara_hardware.backends finds them by this group).
        'scara_hardware.backends': [
            'canopen = scara_cia402.master:CanopenBackend',
        ],
    },
)
