<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypenslocation="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>vsfuzzy_tuning</name>
  <version>0.1.0</version>
  <description>The fair tuner of the vsfuzzy control laws (Optuna: one objective, budget and trial count for every law, Pareto fronts, studies shared through PostgreSQL), its report, and the comparison of the tuned laws with the objective noise beside every difference.</description>
  <maintainer email="dev@vsfuzzy.invalid">vsfuzzy developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-optuna-pip</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-sqlalchemy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>scara_model</exec_depend>
  <exec_depend>vsfuzzy_analysis</exec_depend>
  <exec_depend>vsfuzzy_controller</exec_depend>
  <exec_depend>vsfuzzy_experiments</exec_depend>
  <exec_depend>vsfuzzy_inference</exec_depend>
  <exec_depend>vsfuzzy_params</exec_depend>
  <exec_depend>vsfuzzy_scenarios</exec_depend>

  <test_depend>ament_flake8</test_depend>
  <test_depend>ament_pep257</test_depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>vsfuzzy_bringup</test_depend>
  <test_depend>vsfuzzy_ros</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
