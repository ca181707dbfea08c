<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypenslocation="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>scara_cia402</name>
  <version>0.1.0</version>
  <description>CiA 402 servo drives over CANopen: the drive profile (pure), the bus description, the master and the bridge's backend 'canopen', the drives' EDS.</description>
  <maintainer email="dev@vsfuzzy.invalid">vsfuzzy developers</maintainer>
  <license>Apache-2.0</license>

  <!-- DEPS -->

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
