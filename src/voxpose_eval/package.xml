<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>voxpose_eval</name>
  <version>0.1.0</version>
  <description>Evaluation against ground truth (contract section 5 metrics, voxpose eval) and figures.</description>
  <maintainer email="voxpose-dev@example.com">voxpose developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>voxpose_common</exec_depend>
  <exec_depend>voxpose_sim</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-opencv</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
