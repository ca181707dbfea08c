<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypenslocation="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>scara_sim</name>
  <version>0.1.0</version>
  <description>The simulated SCARA (coupled stick-slip dynamics, resolver quantisation, disturbances) in lock-step or real time.</description>
  <maintainer email="dev@vsfuzzy.invalid">vsfuzzy developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>scara_hardware</exec_depend>
  <exec_depend>scara_model</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>vsfuzzy_msgs</exec_depend>
  <exec_depend>vsfuzzy_params</exec_depend>
  <exec_depend>vsfuzzy_ros</exec_depend>

  <test_depend>ament_flake8</test_depend>
  <test_depend>ament_pep257</test_depend>
  <test_depend>python3-hypothesis</test_depend>
  <test_depend>python3-numpy</test_depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-scipy</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
