<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypenslocation="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>vsfuzzy_bringup</name>
  <version>0.1.0</version>
  <description>Bring-up of vsfuzzy experiments (the launch role): a scenario's nodes started as separate processes over DDS or through the hardware bridge, watched and recorded; two hosts from network namespaces.</description>
  <maintainer email="dev@vsfuzzy.invalid">vsfuzzy developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>scara_board_link</exec_depend>
  <exec_depend>scara_cia402</exec_depend>
  <exec_depend>scara_hardware</exec_depend>
  <exec_depend>scara_model</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>vsfuzzy_analysis</exec_depend>
  <exec_depend>vsfuzzy_bag</exec_depend>
  <exec_depend>vsfuzzy_msgs</exec_depend>
  <exec_depend>vsfuzzy_ros</exec_depend>
  <exec_depend>vsfuzzy_scenarios</exec_depend>

  <test_depend>ament_flake8</test_depend>
  <test_depend>ament_pep257</test_depend>
  <test_depend>python3-mcap-pip</test_depend>
  <test_depend>python3-mcap-ros2-support-pip</test_depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-rosbags-pip</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
