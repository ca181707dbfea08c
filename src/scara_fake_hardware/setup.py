from setuptools import find_packages, setup

package_name = 'scara_fake_hardware'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    extras_require={'test': ['pytest']},
    maintainer='vsfuzzy developers',
    maintainer_email='dev@vsfuzzy.invalid',
    description='Fake hardware for the hardware bridge: an emulator of the I/O board and an '
    'emulator of two CiA 402 drives, each with the simulated arm behind it.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'device_emulator = scara_fake_hardware.device_emulator:main',
            'cia402_emulator = scara_fake_hardware.cia402_emulator:main',
        ],
    },
)
