<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypenslocation="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>scara_fake_hardware</name>
  <version>0.1.0</version>
  <description>Fake hardware for the hardware bridge: an emulator of the I/O board and an emulator of two CiA 402 drives, each with the simulated arm behind it.</description>
  <maintainer email="dev@vsfuzzy.invalid">vsfuzzy developers</maintainer>
  <license>Apache-2.0</license>

  <!-- DEPS -->

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
