<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypenslocation="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>scara_board_link</name>
  <version>0.1.0</version>
  <description>The bus to the project's I/O board: protocol v3 (pure), its transports, the link thread, the key, counter conversions, and the bridge's backend 'link'.</description>
  <maintainer email="dev@vsfuzzy.invalid">vsfuzzy developers</maintainer>
  <license>Apache-2.0</license>

  <!-- DEPS -->

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
