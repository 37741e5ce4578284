from glob import glob

from setuptools import find_packages, setup

package_name = 'anat_bringup'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
        ('share/' + package_name + '/launch', glob('launch/*.launch.py')),
    ],
    install_requires=['setuptools'],
    extras_require={'test': ['pytest']},
    zip_safe=False,
    maintainer='ANAT developers',
    maintainer_email='dev@anat.invalid',
    description='The ANAT graph defined once: experiment, launch, offline loop, benchmark, '
                'bags (record, play, report).',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'anat_experiment = anat_bringup.experiment_cli:main',
            'anat_graph = anat_bringup.graph_cli:main',
            'anat_pingpong = anat_bringup.pingpong_cli:main',
            'anat_offline_sim = anat_bringup.simulation:main',
            'anat_benchmark = anat_bringup.benchmark:main',
            'anat_record = anat_bringup.record_cli:main',
            'anat_report = anat_bringup.report:main',
            'anat_play = anat_bringup.play_cli:main',
            'anat_compare = anat_bringup.compare:main',
        ],
    },
)
