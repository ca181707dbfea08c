from glob import glob

from setuptools import find_packages, setup

package_name = 'vsfuzzy_experiments'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config/scenarios', glob('config/scenarios/*.yaml')),
        ('share/' + package_name + '/config', ['config/foxglove_layout.json']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    extras_require={'test': ['pytest']},
    maintainer='vsfuzzy developers',
    maintainer_email='dev@vsfuzzy.invalid',
    description='Experiments of the vsfuzzy project: scenarios, the experiment runner, MCAP bag '
    'recording and replay, analysis (ISE, steady-state errors, plots, reports).',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'record = vsfuzzy_experiments.entry:record',
            'play = vsfuzzy_experiments.play:main',
            'analyse = vsfuzzy_experiments.analyse_cli:main',
            'experiment = vsfuzzy_experiments.entry:experiment',
            'demo = vsfuzzy_experiments.entry:demo',
            'reproduce_paper = vsfuzzy_experiments.entry:reproduce_paper',
            'figure = vsfuzzy_experiments.cli:figure_main',
            'live_view = vsfuzzy_experiments.entry:live_view',
        ],
    },
)
