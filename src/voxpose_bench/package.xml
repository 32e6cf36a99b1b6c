<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>voxpose_bench</name>
  <version>0.1.0</version>
  <description>Every benchmark (voxpose bench): the stages' (carving, segmentation, tracker, generalization) and the graph's (graph, soak, hosts).</description>
  <maintainer email="voxpose-dev@example.com">voxpose developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>voxpose_capture</exec_depend>
  <exec_depend>voxpose_carving</exec_depend>
  <exec_depend>voxpose_common</exec_depend>
  <exec_depend>voxpose_eval</exec_depend>
  <exec_depend>voxpose_msgs</exec_depend>
  <exec_depend>voxpose_segmentation</exec_depend>
  <exec_depend>voxpose_sim</exec_depend>
  <exec_depend>voxpose_tools</exec_depend>
  <exec_depend>voxpose_tracker</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-opencv</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
