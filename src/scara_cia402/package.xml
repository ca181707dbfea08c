<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypenslocation="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>scara_cia402</name>
  <version>0.1.0</version>
  <description>CiA 402 servo drives over CANopen: the drive profile (pure), the bus description, the master and the bridge's backend 'canopen', the drives' EDS.</description>
  <maintainer email="dev@vsfuzzy.invalid">vsfuzzy developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>python3-canopen-pip</exec_depend>
  <exec_depend>scara_hardware</exec_depend>
  <exec_depend>vsfuzzy_params</exec_depend>
  <exec_depend>vsfuzzy_ros</exec_depend>

  <test_depend>ament_flake8</test_depend>
  <test_depend>ament_pep257</test_depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>scara_model</test_depend>
  <test_depend>std_msgs</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
