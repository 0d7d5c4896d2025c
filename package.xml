<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>dtwin_ros</name>
  <version>0.1.0</version>
  <description>Digital twin of the Roam Air electric motorcycle powertrain (battery, FOC controller,
    IPMSM motor, vehicle dynamics) as a ROS 2 node graph, with trip replay and validation.</description>
  <maintainer email="dtwin@example.invalid">dtwin_ros developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- pack ageing: NREL BLAST-Lite 1.1.1 from PyPI (requirements-nodeps.txt) -->
  <exec_depend>python3-blast-lite-pip</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
