<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>voxpose_tools</name>
  <version>0.1.0</version>
  <description>Tools around the voxpose graph: the voxpose command, supervisor, process, live and demo, bag player and recorder, launch file.</description>
  <maintainer email="voxpose-dev@example.com">voxpose developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <!-- only for launch/voxpose.launch.py (ros2 launch); the supervisor needs neither -->
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>voxpose_capture</exec_depend>
  <exec_depend>voxpose_carving</exec_depend>
  <exec_depend>voxpose_common</exec_depend>
  <exec_depend>voxpose_eval</exec_depend>
  <exec_depend>voxpose_msgs</exec_depend>
  <!-- the supervisor and the launch file run segmentation_node -->
  <exec_depend>voxpose_segmentation</exec_depend>
  <exec_depend>voxpose_sim</exec_depend>
  <exec_depend>voxpose_tracker</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
