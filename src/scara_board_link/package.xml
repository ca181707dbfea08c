<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypenslocation="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>scara_board_link</name>
  <version>0.1.0</version>
  <description>The bus to the project's I/O board: protocol v3 (pure), its transports, the link thread, the key, counter conversions, and the bridge's backend 'link'.</description>
  <maintainer email="dev@vsfuzzy.invalid">vsfuzzy developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>python3-serial</exec_depend>
  <exec_depend>scara_hardware</exec_depend>
  <exec_depend>scara_model</exec_depend>
  <exec_depend>vsfuzzy_params</exec_depend>

  <test_depend>ament_flake8</test_depend>
  <test_depend>ament_pep257</test_depend>
  <test_depend>diagnostic_msgs</test_depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>rclpy</test_depend>
  <test_depend>std_msgs</test_depend>
  <test_depend>vsfuzzy_ros</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
