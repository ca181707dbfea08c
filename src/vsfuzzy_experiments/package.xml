<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypenslocation="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>vsfuzzy_experiments</name>
  <version>0.1.0</version>
  <description>Experiments of the vsfuzzy project: the paper reproduction, the benchmarks, the commands the scripts call, and every executable of the experiments (record, play, analyse, live_view, experiment, demo, figure, reproduce_paper).</description>
  <maintainer email="dev@vsfuzzy.invalid">vsfuzzy developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>path_planner</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-rosbags-pip</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>scara_cia402</exec_depend>
  <exec_depend>scara_model</exec_depend>
  <exec_depend>scara_sim</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>vsfuzzy_analysis</exec_depend>
  <exec_depend>vsfuzzy_bag</exec_depend>
  <exec_depend>vsfuzzy_bringup</exec_depend>
  <exec_depend>vsfuzzy_controller</exec_depend>
  <exec_depend>vsfuzzy_inference</exec_depend>
  <exec_depend>vsfuzzy_live</exec_depend>
  <exec_depend>vsfuzzy_params</exec_depend>
  <exec_depend>vsfuzzy_ros</exec_depend>
  <exec_depend>vsfuzzy_scenarios</exec_depend>

  <test_depend>ament_flake8</test_depend>
  <test_depend>ament_pep257</test_depend>
  <test_depend>geometry_msgs</test_depend>
  <test_depend>nav_msgs</test_depend>
  <test_depend>python3-mcap-pip</test_depend>
  <test_depend>python3-mcap-ros2-support-pip</test_depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>vsfuzzy_msgs</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
