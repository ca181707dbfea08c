from setuptools import find_packages, setup

package_name = 'scara_board_link'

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
    description="The bus to the project's I/O board: protocol v3 (pure), its transports, the link "
    "thread, the key, counter conversions, and the bridge's backend 'link'.",
    license='Apache-2.0',
    entry_points={
        # The bridge's backends (scara_hardware.backends finds them by this group).
        'scara_hardware.backends': [
            'link = scara_board_link.backend:BoardLinkBackend',
        ],
    },
)
