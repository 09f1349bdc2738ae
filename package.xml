<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>quad_ros</name>
  <version>0.1.0</version>
  <description>
    A quadcopter simulated and flown in closed loop through noisy GPS, IMU and
    gyro models, a Kalman filter and a discrete LQR controller along a
    reference path, with deterministic lockstep sim time.
  </description>
  <maintainer email="maintainers@quad-ros.invalid">quad_ros maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <!-- Python packages from pip (pinned in requirements.txt). These two keys
       are in rosdep's python.yaml and resolve to pip installs. control and
       rosbags (the recorder's bag writer) have no rosdep key: they are
       installed with pip, see the README. filterpy is the tests' independent
       reference for the Kalman filter, whose equations the estimator runs. -->
  <exec_depend>pymap3d-pip</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-filterpy-pip</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
