from setuptools import find_packages, setup

package_name = 'anat_description'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    package_data={package_name: ['urdf/*.urdf']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/urdf', ['anat_description/urdf/anat.urdf']),
    ],
    install_requires=['setuptools'],
    extras_require={'test': ['pytest']},
    zip_safe=False,
    maintainer='ANAT developers',
    maintainer_email='dev@anat.invalid',
    description='URDF, physical parameters and Pinocchio model of the ANAT trunk robot.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'anat_urdf = anat_description.urdf_builder:main',
        ],
        # The robot's test fixtures (anat, anat_full, rng) for every package's tests.
        'pytest11': [
            'anat_description = anat_description.testing',
        ],
    },
)
