<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypenslocation="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>vsfuzzy_analysis</name>
  <version>0.1.0</version>
  <description>Analysis of vsfuzzy runs, pure (no process started): a bag read into a run, the metrics (ISE, floors, steady-state errors, the laws' measures), plots and reports, the analyse command.</description>
  <maintainer email="dev@vsfuzzy.invalid">vsfuzzy developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>path_planner</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-rosbags-pip</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>scara_model</exec_depend>
  <exec_depend>scara_sim</exec_depend>
  <exec_depend>vsfuzzy_bag</exec_depend>
  <exec_depend>vsfuzzy_msgs</exec_depend>
  <exec_depend>vsfuzzy_params</exec_depend>

  <test_depend>ament_flake8</test_depend>
  <test_depend>ament_pep257</test_depend>
  <test_depend>python3-hypothesis</test_depend>
  <test_depend>python3-mcap-pip</test_depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>std_msgs</test_depend>
  <test_depend>vsfuzzy_ros</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
