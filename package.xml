<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>dtwin_ros</name>
  <version>0.1.0</version>
  <description>Digital twin of the Roam Air electric motorcycle powertrain (battery, FOC controller,
    IPMSM motor, vehicle dynamics) as a ROS 2 node graph, with trip replay and validation.</description>
  <maintainer email="dtwin@example.invalid">dtwin_ros developers</maintainer>
  <license>Apache-2.0</license>

  <!-- Every runtime pin of requirements.txt: rosdep keys where rosdep has one, else the PyPI
       name (rosdep's "-pip" keys where they exist). -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rmw_fastrtps_cpp</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-numba</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>mcap</exec_depend>
  <exec_depend>mcap-ros2-support</exec_depend>
  <exec_depend>python3-rosbags-pip</exec_depend>
  <exec_depend>zstandard</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>foxglove-sdk</exec_depend>
  <exec_depend>python3-websockets</exec_depend>
  <exec_depend>python3-gpxpy</exec_depend>
  <exec_depend>python3-can</exec_depend>
  <exec_depend>python3-cantools-pip</exec_depend>
  <exec_depend>python3-serial</exec_depend>
  <exec_depend>dask</exec_depend>
  <exec_depend>distributed</exec_depend>
  <exec_depend>pyarrow</exec_depend>
  <exec_depend>cloudpickle</exec_depend>
  <exec_depend>SALib</exec_depend>
  <exec_depend>python3-pandas</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>ruff</test_depend>
  <test_depend>import-linter</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
