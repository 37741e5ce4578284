from setuptools import find_packages, setup

package_name = 'anat_ros_util'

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
    description='The rclpy node toolbox of the ANAT packages.',
    license='Apache-2.0',
)
