from setuptools import find_packages, setup

package_name = 'vsfuzzy_bringup'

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
    description="Bring-up of vsfuzzy experiments (the launch role): a scenario's nodes started as "
    'separate processes over DDS or through the hardware bridge, watched and recorded; two '
    'hosts from network namespaces.',
    license='Apache-2.0',
)
