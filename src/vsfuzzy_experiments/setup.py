from setuptools import find_packages, setup

package_name = 'vsfuzzy_experiments'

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
    description='Experiments of the vsfuzzy project: the paper reproduction, the benchmarks, the '
    'commands the scripts call, and every executable of the experiments (record, play, analyse, '
    'live_view, experiment, demo, figure, reproduce_paper).',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'record = vsfuzzy_experiments.entry:record',
            'play = vsfuzzy_experiments.entry:play',
            'analyse = vsfuzzy_experiments.entry:analyse',
            'experiment = vsfuzzy_experiments.entry:experiment',
            'demo = vsfuzzy_experiments.entry:demo',
            'reproduce_paper = vsfuzzy_experiments.entry:reproduce_paper',
            'figure = vsfuzzy_experiments.cli:figure_main',
            'live_view = vsfuzzy_experiments.entry:live_view',
        ],
    },
)
