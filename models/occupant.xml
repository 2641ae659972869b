<mujoco model="vom_n3">
  <compiler angle="radian" inertiafromgeom="false"/>

  <option timestep="0.0001" gravity="0 0 -9.80664" integrator="RK4">
    <flag contact="disable"/>
  </option>

  <visual>
    <global offwidth="1280" offheight="720"/>
  </visual>

  <extension>
    <plugin plugin="vom.occupant">
      <instance name="occupant">
        <config key="n" value="3"/>
        <config key="element_length" value="0.287782 0.131318 0.1651"/>
        <config key="element_offset" value="0.11683999999999999 0.11683999999999999 0.11683999999999999"/>
        <config key="stop_front" value="0.9162978572970231 0.2775073510670984 1.0471975511965976 0.17453292519943295 0.0"/>
        <config key="stop_back" value="0.2181661564992912 0.06806784082777885 0.2617993877991494 0.5235987755982988 0.0"/>
        <config key="stop_side" value="0.4799655442984406 0.14835298641951802 0.4363323129985824 0.4363323129985824 0.0"/>
        <config key="stop_twist" value="0.5288347633542818 0.3438298626428829 0.0 0.0 1.0471975511965976"/>
        <config key="ramp" value="0.08726646259971647 0.08726646259971647 0.08726646259971647 0.08726646259971647 0.08726646259971647"/>
        <config key="stop_bending_k" value="25868.321193749358 0.0 0.0 25868.321193749358 0.0 0.0 14682.020136992878 0.0 0.0 29364.040273985756 0.0 0.0 0.0 0.0 0.0"/>
        <config key="stop_bending_c" value="0.0 0.0 0.0 0.0 0.0 0.0 0.2260565005219538 0.0 0.0 0.4521130010439076 0.0 0.0 0.0 0.0 0.0"/>
        <config key="stop_twist_k" value="12429.223396396086 0.0 0.0 12429.223396396086 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 12429.223396396086 0.0 0.0"/>
        <config key="stop_twist_c" value="0.4521130010439076 0.0 0.0 0.4521130010439076 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.2260565005219538 0.0 0.0"/>
        <config key="elastic_bending_k" value="0.0 0.0 0.0 0.0 0.0 0.0 67.81695015658615 0.0 0.0 135.6339003131723 0.0 0.0 0.0 0.0 0.0"/>
        <config key="elastic_bending_c" value="0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0"/>
        <config key="elastic_twist_k" value="0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 67.81695015658615 0.0 0.0"/>
        <config key="elastic_twist_c" value="0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0"/>
        <config key="muscle_bending" value="0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.739115555718762 9.554965485979492 8.766254265501596 0.0 0.739115555718762 9.554965485979492 8.766254265501596 0.0 0.0 0.0 0.0 0.0"/>
        <config key="muscle_twist" value="0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.739115555718762 2.3926255038062467 8.766254265501596 0.0"/>
        <config key="neck_l_eq" value="0.1016"/>
        <config key="neck_k" value="253933.91110739083 0.0 0.0"/>
        <config key="neck_c" value="604.1875816003437 0.0 0.0"/>
        <config key="neck_muscle" value="14.56692913385827 7413.7026921008355 172.90026246719162 0.0"/>
        <config key="slide_origin" value="0.0 0.0 -0.1016"/>
        <config key="ref_w0" value="0.0 0.0 1.0 0.0 0.0 1.0"/>
        <config key="ref_psi0" value="0.0 0.0"/>
        <config key="ref_s0" value="0.0 0.0 -0.1016"/>
        <config key="ref_c0" value="0.0 0.0 -1.0"/>
        <config key="ref_psih0" value="0.0"/>
      </instance>
    </plugin>
  </extension>

  <worldbody>
    <camera name="side" quat="0.707107 0.707107 0 0" pos="0 -2.2 -0.1"/>
    <camera name="front" quat="0.5 0.5 0.5 0.5" pos="2.2 0 -0.1"/>
    <camera name="oblique" quat="0.719257 0.579847 0.24018 0.297926" pos="1.6 -1.6 0.5"/>
    <light name="key" pos="1 -2 2" dir="-0.371391 0.742781 -0.557086"/>
    <body name="element1">
      <inertial pos="0 0 0" mass="20.1834" diaginertia="0.276813 0.204503 0.203373"/>
      <joint name="root" type="free"/>
      <geom name="element1_geom" size="0.1143 0.1651 0.143891" type="ellipsoid" contype="0" conaffinity="0" rgba="0.55 0.6 0.75 1" mass="0"/>
      <site name="joint1_site" size="0.01" pos="-0.11684 0 -0.143891"/>
      <site name="element1_com" size="0.012" rgba="0.9 0.3 0.2 1"/>
      <site name="nt" size="0.012" pos="-0.11684 0 0.143891" rgba="0.2 0.7 0.3 1"/>
      <body name="element2" pos="0 0 -0.20955">
        <inertial pos="0 0 0" mass="9.19416" diaginertia="0.0760388 0.0432732 0.0928735"/>
        <joint name="joint1" type="ball" pos="-0.11684 0 0.065659"/>
        <geom name="element2_geom" size="0.1143 0.1651 0.065659" type="ellipsoid" contype="0" conaffinity="0" rgba="0.6 0.65 0.8 1" mass="0"/>
        <site name="joint2_site" size="0.01" pos="-0.11684 0 -0.065659"/>
        <site name="element2_com" size="0.012" rgba="0.9 0.3 0.2 1"/>
        <body name="element3" pos="0 0 -0.148209">
          <inertial pos="0 0 0" mass="11.6022" diaginertia="0.105302 0.0641754 0.116939"/>
          <joint name="joint2" type="ball" pos="-0.11684 0 0.08255"/>
          <geom name="element3_geom" size="0.1143 0.1651 0.08255" type="ellipsoid" contype="0" conaffinity="0" rgba="0.5 0.55 0.7 1" mass="0"/>
          <site name="element3_com" size="0.012" rgba="0.9 0.3 0.2 1"/>
        </body>
      </body>
      <body name="head" pos="-0.062865 0 0.397891">
        <inertial pos="0 0 0" mass="7.15101" diaginertia="0.041488 0.0499393 0.0249696"/>
        <joint name="neck_x" type="slide" axis="1 0 0"/>
        <joint name="neck_y" type="slide" axis="0 -1 0"/>
        <joint name="neck_z" type="slide" axis="0 0 -1"/>
        <joint name="nh" type="ball" pos="-0.053975 0 -0.1524"/>
        <geom name="head_geom" size="0.10795 0.0762 0.1524" type="ellipsoid" contype="0" conaffinity="0" rgba="0.85 0.7 0.6 1" mass="0"/>
        <site name="nh_site" size="0.012" pos="-0.053975 0 -0.1524" rgba="0.2 0.7 0.3 1"/>
        <site name="head_com" size="0.012" rgba="0.9 0.3 0.2 1"/>
      </body>
    </body>
  </worldbody>

  <tendon>
    <spatial name="neck" width="0.025" rgba="0.8 0.6 0.5 1" springlength="0.1016">
      <site site="nt"/>
      <site site="nh_site"/>
    </spatial>
  </tendon>

  <actuator>
    <plugin name="dissipation" joint="neck_x" actdim="1" instance="occupant"/>
  </actuator>
</mujoco>
