from setuptools import find_packages, setup

package_name = 'anat_experiment'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools'],
    extras_require={'test': ['pytest']},
    zip_safe=False,
    maintainer='ANAT developers',
    maintainer_email='dev@anat.invalid',
    description='The ANAT rectangle experiment on the graph: the runner, the offline loop, '
                'metrics, figures and reports, bags (record, play), the law comparison.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'anat_experiment = anat_experiment.experiment_cli:main',
            'anat_offline_sim = anat_experiment.simulation:main',
            'anat_record = anat_experiment.record_cli:main',
            'anat_report = anat_experiment.report:main',
            'anat_play = anat_experiment.play_cli:main',
            'anat_compare = anat_experiment.compare:main',
        ],
    },
)
