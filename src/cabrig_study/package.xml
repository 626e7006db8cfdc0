<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>cabrig_study</name>
  <version>0.1.0</version>
  <description>The thesis study through the node graph or its offline twin: graph launcher, runner, findings, report; sweeps and gain tuning (cabrig_sweep, cabrig_tune).</description>
  <maintainer email="maintainers@cabrig.invalid">cabrig maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>cabrig_common</exec_depend>
  <exec_depend>cab_controller</exec_depend>
  <exec_depend>cab_plant</exec_depend>
  <exec_depend>road_rig</exec_depend>
  <exec_depend>comfort_eval</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>python3-numba</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-numba</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-optuna-pip</exec_depend>
  <exec_depend>python3-tqdm-pip</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
