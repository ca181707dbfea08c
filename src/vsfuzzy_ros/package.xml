<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypenslocation="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>vsfuzzy_ros</name>
  <version>0.1.0</version>
  <description>The thin ROS layer the vsfuzzy nodes share: parameter specifications and their
    declaration with descriptors, QoS profiles, JointState conversion and validation, and the node
    main loop (executor choice, clean shutdown on SIGINT/SIGTERM).</description>
  <maintainer email="dev@vsfuzzy.invalid">vsfuzzy developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>vsfuzzy_params</exec_depend>

  <test_depend>ament_flake8</test_depend>
  <test_depend>ament_pep257</test_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
