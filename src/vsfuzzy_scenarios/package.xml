<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypenslocation="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>vsfuzzy_scenarios</name>
  <version>0.1.0</version>
  <description>Scenarios of vsfuzzy, pure (no ROS graph, no process): the scenario YAMLs, their loading, overrides and validation, the shipped tuned configurations, and a scenario run in-process.</description>
  <maintainer email="dev@vsfuzzy.invalid">vsfuzzy developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>path_planner</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>scara_model</exec_depend>
  <exec_depend>scara_sim</exec_depend>
  <exec_depend>vsfuzzy_analysis</exec_depend>
  <exec_depend>vsfuzzy_controller</exec_depend>
  <exec_depend>vsfuzzy_params</exec_depend>

  <test_depend>ament_flake8</test_depend>
  <test_depend>ament_pep257</test_depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>scara_hardware</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
