<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>metro_ato</name>
  <version>0.1.0</version>
  <description>Automatic Train Operation for metros: energy-efficient speed-profile planning
    (coast-mode RR-ABC, baselines, exact optimum) and robust speed tracking (ATSMC+DOB),
    after Wang et al., Energies 2020, 13, 6093.</description>
  <maintainer email="metro-ato@example.org">metro_ato developers</maintainer>
  <license>BSD-2-Clause</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
