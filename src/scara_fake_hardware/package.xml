<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypenslocation="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>scara_fake_hardware</name>
  <version>0.1.0</version>
  <description>Fake hardware for the hardware bridge: an emulator of the I/O board and an emulator of two CiA 402 drives, each with the simulated arm behind it.</description>
  <maintainer email="dev@vsfuzzy.invalid">vsfuzzy developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>python3-can-pip</exec_depend>
  <exec_depend>python3-canopen-pip</exec_depend>
  <exec_depend>scara_board_link</exec_depend>
  <exec_depend>scara_cia402</exec_depend>
  <exec_depend>scara_model</exec_depend>
  <exec_depend>scara_sim</exec_depend>
  <exec_depend>vsfuzzy_params</exec_depend>

  <test_depend>ament_flake8</test_depend>
  <test_depend>ament_pep257</test_depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>scara_hardware</test_depend>
  <test_depend>vsfuzzy_ros</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
