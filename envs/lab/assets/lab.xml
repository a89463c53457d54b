<!--
  The chemistry lab of ROMAN / HIKER, written from primitives for MuJoCo and MJX.
  z-up, metres, kilograms.  See envs/lab/scene.py for the names the task code reads.

  Layout (top view, robot side is -y):
      lab machine (x<0)       button       cabinet (x>0) -> conveyor (+x)
      drawer slides toward -y              door hinged at its left edge, opens toward -y
  Collision: every geom has contype=conaffinity=0; the only contacts are the explicit
  <pair>s at the end of this file (MJX pays for every pair in every physics step).
  The vial is a capsule (MJX has no cylinder-box contact). It stands upright in a holder of
  three capsule bars (above its centre of mass, so it hangs upright) in the drawer (our reading of "lying in the drawer": the hand's
  rotation is fixed pointing down, so the vial must be grasped from above).
-->
<mujoco model="roman_chemistry_lab">
  <compiler angle="radian" autolimits="true"/>
  <!-- Timing lives in envs/lab/config.py (LabTiming); the timestep here is overwritten there. -->
  <option timestep="0.005" integrator="implicitfast" cone="pyramidal" solver="Newton"
          iterations="6" ls_iterations="8" jacobian="dense" gravity="0 0 -9.81">
    <flag eulerdamp="disable"/>
  </option>
  <size memory="4M"/>
  <custom>
    <!-- MJX only: keep the 16 deepest contacts of each condim group for the solver (the
         condim-3 group has 35 potential contacts, at most ~15 can touch at once: vial base 4
         + vial guides 3 + cover 4 + rack 4). C MuJoCo ignores it; it has only the active ones. -->
    <numeric name="max_contact_points" data="16"/>
  </custom>

  <default>
    <geom contype="0" conaffinity="0" condim="3" friction="1 0.005 0.0001"
          solref="0.01 1" solimp="0.95 0.99 0.001"/>
    <!-- explicit pairs take their solver parameters from here, not from <geom> -->
    <pair condim="3" friction="1 1 0.005 0.0001 0.0001" solref="0.01 1" solimp="0.99 0.999 0.001"/>
    <default class="support">
      <pair solref="0.02 1" solimp="0.9 0.95 0.001"/>
    </default>
    <default class="visual">
      <geom contype="0" conaffinity="0" group="1"/>
    </default>
    <default class="bar">
      <geom type="capsule" size="0.01" rgba="0.75 0.75 0.8 1"/>
    </default>
  </default>

  <visual>
    <global offwidth="640" offheight="480"/>
  </visual>
  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.85 0.85 0.85" rgb2="0.75 0.75 0.75"
             width="256" height="256"/>
    <material name="floor" texture="grid" texrepeat="8 8"/>
  </asset>

  <worldbody>
    <light pos="0 -0.6 1.6" dir="0 0.4 -1" diffuse="0.8 0.8 0.8"/>
    <camera name="overview" pos="0.1 -1.35 1.05" xyaxes="1 0 0 0 0.62 0.78"/>
    <geom name="table" type="plane" size="1.5 1.5 0.05" material="floor"/>

    <!-- ================= lab machine ================= -->
    <geom name="machine_left" class="visual" type="box" pos="-0.51 0.15 0.18" size="0.01 0.15 0.18" rgba="0.3 0.45 0.6 1"/>
    <geom name="machine_right" class="visual" type="box" pos="-0.19 0.15 0.18" size="0.01 0.15 0.18" rgba="0.3 0.45 0.6 1"/>
    <geom name="machine_back" class="visual" type="box" pos="-0.35 0.295 0.18" size="0.16 0.005 0.18" rgba="0.3 0.45 0.6 1"/>
    <!-- top plate: support for the box cover on the unpacking pad -->
    <geom name="machine_top" type="box" pos="-0.35 0.15 0.35" size="0.17 0.16 0.01" rgba="0.3 0.45 0.6 1"/>
    <site name="unpacking_pad" type="box" pos="-0.35 0.17 0.3605" size="0.11 0.04 0.0005" rgba="0.2 0.8 0.2 1"/>

    <body name="drawer" pos="-0.35 0.15 0.05">
      <joint name="drawer" type="slide" axis="0 -1 0" range="0 0.30" damping="40" armature="0.5"/>
      <inertial pos="0 0 0" mass="5" diaginertia="0.05 0.05 0.05"/>
      <!-- floor: supports the cover and the vial -->
      <geom name="drawer_floor" type="box" pos="0 0 0" size="0.14 0.13 0.01" rgba="0.55 0.55 0.6 1"/>
      <geom class="visual" type="box" pos="0 -0.135 0.05" size="0.15 0.005 0.06" rgba="0.3 0.45 0.6 1"/>
      <geom class="visual" type="box" pos="-0.135 0 0.035" size="0.005 0.13 0.035" rgba="0.5 0.5 0.55 1"/>
      <geom class="visual" type="box" pos="0.135 0 0.035" size="0.005 0.13 0.035" rgba="0.5 0.5 0.55 1"/>
      <geom name="drawer_handle" type="capsule" fromto="-0.06 -0.175 0.07 0.06 -0.175 0.07" size="0.008" rgba="0.9 0.9 0.9 1"/>
      <geom class="visual" type="capsule" fromto="-0.05 -0.14 0.07 -0.05 -0.175 0.07" size="0.005"/>
      <geom class="visual" type="capsule" fromto="0.05 -0.14 0.07 0.05 -0.175 0.07" size="0.005"/>
      <site name="drawer_handle" pos="0 -0.175 0.07" size="0.004"/>
      <!-- vial holder: a triangle of three capsule bars 4 cm above the floor (vial axis at holder_center) -->
      <site name="vial_holder" pos="-0.09 -0.04 0.01" size="0.004"/>
      <geom name="holder_bar0" class="bar" size="0.005" fromto="-0.1299 -0.058 0.10 -0.0501 -0.058 0.10"/>
      <geom name="holder_bar1" class="bar" size="0.005" fromto="-0.1262 -0.0652 0.10 -0.0838 0.0082 0.10"/>
      <geom name="holder_bar2" class="bar" size="0.005" fromto="-0.0538 -0.0652 0.10 -0.0962 0.0082 0.10"/>
      <site name="cover_rest" pos="0.045 0.0 0.01" size="0.004"/>
    </body>

    <!-- ================= cabinet + conveyor ================= -->
    <geom name="cabinet_floor" type="box" pos="0.30 0.225 0.03" size="0.18 0.175 0.03" rgba="0.6 0.5 0.35 1"/>
    <geom class="visual" type="box" pos="0.115 0.225 0.22" size="0.005 0.175 0.16" rgba="0.6 0.5 0.35 1"/>
    <geom class="visual" type="box" pos="0.485 0.225 0.22" size="0.005 0.175 0.16" rgba="0.6 0.5 0.35 1"/>
    <geom class="visual" type="box" pos="0.30 0.395 0.22" size="0.18 0.005 0.16" rgba="0.6 0.5 0.35 1"/>
    <!-- cabinet top and conveyor belt at the same height: one support geom for the rack -->
    <geom name="cabinet_top" type="box" pos="0.49 0.225 0.39" size="0.37 0.175 0.01" rgba="0.6 0.5 0.35 1"/>
    <geom class="visual" type="box" pos="0.72 0.225 0.401" size="0.14 0.12 0.001" rgba="0.15 0.15 0.15 1"/>
    <site name="rack_pad" type="box" pos="0.30 0.225 0.4005" size="0.15 0.095 0.0005" rgba="0.2 0.2 0.9 1"/>
    <site name="conveyor_end" type="box" pos="0.60 0.225 0.4015" size="0.02 0.1 0.0005" rgba="0.9 0.6 0.1 1"/>
    <geom class="visual" type="box" pos="0.72 0.225 0.20" size="0.14 0.12 0.19" rgba="0.35 0.35 0.35 1"/>

    <body name="door" pos="0.12 0.045 0.22">
      <joint name="door" type="hinge" axis="0 0 -1" range="0 2.0944" damping="0.4" armature="0.02"/>
      <inertial pos="0.18 0 0" mass="1.5" diaginertia="0.02 0.02 0.02"/>
      <geom class="visual" type="box" pos="0.18 0 0" size="0.18 0.005 0.16" rgba="0.7 0.6 0.45 0.6"/>
      <geom name="door_handle" type="capsule" fromto="0.33 -0.035 -0.03 0.33 -0.035 -0.15" size="0.008" rgba="0.9 0.9 0.9 1"/>
      <geom class="visual" type="capsule" fromto="0.33 -0.005 -0.04 0.33 -0.035 -0.04" size="0.005"/>
      <geom class="visual" type="capsule" fromto="0.33 -0.005 -0.14 0.33 -0.035 -0.14" size="0.005"/>
      <site name="door_handle" pos="0.33 -0.035 -0.09" size="0.004"/>
    </body>

    <!-- ================= button ================= -->
    <geom class="visual" type="box" pos="-0.02 0.22 0.085" size="0.04 0.04 0.085" rgba="0.3 0.3 0.3 1"/>
    <body name="button" pos="-0.02 0.22 0.19" gravcomp="1">
      <joint name="button" type="slide" axis="0 0 1" range="-0.02 0" stiffness="250" springref="0" damping="5"/>
      <inertial pos="0 0 0" mass="0.05" diaginertia="1e-5 1e-5 1e-5"/>
      <geom name="button" type="sphere" size="0.025" rgba="0.9 0.1 0.1 1"/>
      <site name="button" pos="0 0 0.025" size="0.004"/>
    </body>

    <!-- ================= free objects ================= -->
    <body name="vial" pos="-0.44 0.11 0.1325">
      <freejoint name="vial"/>
      <inertial pos="0 0 0" mass="0.1" diaginertia="1.8e-4 1.8e-4 8e-6"/>
      <!-- glass: a capsule; flat base: a thin box, so the vial stands without rolling on its round end -->
      <geom name="vial" type="capsule" size="0.012 0.0605" rgba="0.6 0.85 1 0.8"/>
      <geom name="vial_base" type="box" pos="0 0 -0.0685" size="0.009 0.009 0.004" rgba="0.6 0.85 1 0.8"/>
      <site name="vial" pos="0 0 0" size="0.004"/>
      <site name="vial_bottom" pos="0 0 -0.0725" size="0.003"/>
    </body>

    <body name="cover" pos="-0.305 0.15 0.08">
      <freejoint name="cover"/>
      <inertial pos="0 0 0" mass="0.1" diaginertia="2.4e-5 2.8e-4 2.8e-4"/>
      <geom name="cover" type="box" size="0.09 0.018 0.02" rgba="0.95 0.75 0.2 1"/>
      <site name="cover" pos="0 0 0" size="0.004"/>
    </body>

    <body name="rack" pos="0.30 0.225 0.068">
      <freejoint name="rack"/>
      <inertial pos="0 0 0.03" mass="0.5" diaginertia="2e-3 4e-3 5e-3"/>
      <geom name="rack_base" type="box" pos="0 0 0" size="0.14 0.085 0.008" rgba="0.2 0.5 0.3 1"/>
      <!-- hole grid 9 cm above the base (above the vial's centre of mass): 3 bars along x, 5 along y; holes 57 mm x 73 mm pitch -->
      <geom name="rack_bar_x0" class="bar" fromto="-0.124 -0.073 0.098 0.124 -0.073 0.098"/>
      <geom name="rack_bar_x1" class="bar" fromto="-0.124 0 0.098 0.124 0 0.098"/>
      <geom name="rack_bar_x2" class="bar" fromto="-0.124 0.073 0.098 0.124 0.073 0.098"/>
      <geom name="rack_bar_y0" class="bar" fromto="-0.114 -0.083 0.098 -0.114 0.083 0.098"/>
      <geom name="rack_bar_y1" class="bar" fromto="-0.057 -0.083 0.098 -0.057 0.083 0.098"/>
      <geom name="rack_bar_y2" class="bar" fromto="0 -0.083 0.098 0 0.083 0.098"/>
      <geom name="rack_bar_y3" class="bar" fromto="0.057 -0.083 0.098 0.057 0.083 0.098"/>
      <geom name="rack_bar_y4" class="bar" fromto="0.114 -0.083 0.098 0.114 0.083 0.098"/>
      <geom class="visual" type="capsule" fromto="-0.124 -0.083 0.008 -0.124 -0.083 0.098" size="0.006" rgba="0.75 0.75 0.8 1"/>
      <geom class="visual" type="capsule" fromto="0.124 -0.083 0.008 0.124 -0.083 0.098" size="0.006" rgba="0.75 0.75 0.8 1"/>
      <geom class="visual" type="capsule" fromto="-0.124 0.083 0.008 -0.124 0.083 0.098" size="0.006" rgba="0.75 0.75 0.8 1"/>
      <geom class="visual" type="capsule" fromto="0.124 0.083 0.008 0.124 0.083 0.098" size="0.006" rgba="0.75 0.75 0.8 1"/>
      <!-- carrying handle along x above the grid, grasped across y -->
      <geom name="rack_handle" type="capsule" fromto="-0.05 0 0.17 0.05 0 0.17" size="0.009" rgba="0.9 0.9 0.9 1"/>
      <geom class="visual" type="capsule" fromto="-0.05 0 0.098 -0.05 0 0.17" size="0.006"/>
      <geom class="visual" type="capsule" fromto="0.05 0 0.098 0.05 0 0.17" size="0.006"/>
      <site name="rack_handle" pos="0 0 0.17" size="0.004"/>
      <!-- target hole: front row, outer left (clear of the handle for the fingers) -->
      <site name="rack_hole" pos="-0.0855 -0.0365 0.008" size="0.004"/>
    </body>

    <!-- ================= Franka-like hand ================= -->
    <!-- origin = grip point between the finger pads; rotation fixed, gravity compensated -->
    <body name="hand" pos="0 -0.25 0.47" gravcomp="1">
      <joint name="hand_x" type="slide" axis="1 0 0" damping="15" armature="0"/>
      <joint name="hand_y" type="slide" axis="0 1 0" damping="15" armature="0"/>
      <joint name="hand_z" type="slide" axis="0 0 1" damping="15" armature="0"/>
      <inertial pos="0 0 0.08" mass="1.9" diaginertia="0.01 0.01 0.01"/>
      <geom class="visual" type="box" pos="0 0 0.075" size="0.0325 0.0335 0.03" rgba="0.95 0.95 0.95 1"/>
      <geom class="visual" type="box" pos="0 0 0.145" size="0.02 0.02 0.04" rgba="0.3 0.3 0.3 1"/>
      <site name="grip" pos="0 0 0" size="0.005" rgba="1 0 0 1"/>
      <body name="finger_left" pos="0 -0.015 0" gravcomp="1">
        <joint name="finger_left" type="slide" axis="0 -1 0" range="0 0.0175" damping="100" armature="1"/>
        <inertial pos="0 0 0" mass="0.05" diaginertia="1e-5 1e-5 1e-5"/>
        <!-- a pad of two crossed capsules: the vertical one grasps horizontal bars, the
             horizontal one (along x) vertical things; crossed capsules give a contact normal
             along y, so a grasped object is never squeezed out of the pad -->
        <geom name="finger_left" type="capsule" size="0.009 0.02" rgba="0.2 0.2 0.2 1"/>
        <geom name="finger_left_x" type="capsule" size="0.009 0.016" euler="0 1.5708 0" rgba="0.2 0.2 0.2 1"/>
        <geom class="visual" type="box" pos="0 -0.004 0.035" size="0.008 0.006 0.012" rgba="0.2 0.2 0.2 1"/>
        <site name="finger_left" type="box" size="0.026 0.0095 0.03" rgba="0 0 0 0"/>
      </body>
      <body name="finger_right" pos="0 0.015 0" gravcomp="1">
        <joint name="finger_right" type="slide" axis="0 1 0" range="0 0.0175" damping="100" armature="1"/>
        <inertial pos="0 0 0" mass="0.05" diaginertia="1e-5 1e-5 1e-5"/>
        <!-- a pad of two crossed capsules: the vertical one grasps horizontal bars, the
             horizontal one (along x) vertical things; crossed capsules give a contact normal
             along y, so a grasped object is never squeezed out of the pad -->
        <geom name="finger_right" type="capsule" size="0.009 0.02" rgba="0.2 0.2 0.2 1"/>
        <geom name="finger_right_x" type="capsule" size="0.009 0.016" euler="0 1.5708 0" rgba="0.2 0.2 0.2 1"/>
        <geom class="visual" type="box" pos="0 0.004 0.035" size="0.008 0.006 0.012" rgba="0.2 0.2 0.2 1"/>
        <site name="finger_right" type="box" size="0.026 0.0095 0.03" rgba="0 0 0 0"/>
      </body>
    </body>
  </worldbody>

  <contact>
    <!-- fingers with what they grasp, pull or press (condim 4: torsional friction for grasps;
         the drawer handle is hooked and the button pressed: normal force only, condim 1) -->
    <pair geom1="finger_left_x" geom2="vial" condim="4" friction="1.2 1.2 0.01"/>
    <pair geom1="finger_right_x" geom2="vial" condim="4" friction="1.2 1.2 0.01"/>
    <pair geom1="finger_left" geom2="cover" condim="4" friction="1.2 1.2 0.01"/>
    <pair geom1="finger_right" geom2="cover" condim="4" friction="1.2 1.2 0.01"/>
    <pair geom1="finger_left" geom2="rack_handle" condim="4" friction="1.2 1.2 0.01"/>
    <pair geom1="finger_right" geom2="rack_handle" condim="4" friction="1.2 1.2 0.01"/>
    <pair condim="1" geom1="finger_left" geom2="drawer_handle"/>
    <pair condim="1" geom1="finger_right" geom2="drawer_handle"/>
    <pair geom1="finger_left_x" geom2="door_handle" condim="4" friction="1.2 1.2 0.01"/>
    <pair geom1="finger_right_x" geom2="door_handle" condim="4" friction="1.2 1.2 0.01"/>
    <pair condim="1" geom1="finger_left" geom2="button"/>
    <pair condim="1" geom1="finger_right" geom2="button"/>
    <!-- vial with what it stands in or on -->
    <pair class="support" geom1="vial_base" geom2="drawer_floor"/>
    <pair geom1="vial" geom2="holder_bar0"/>
    <pair geom1="vial" geom2="holder_bar1"/>
    <pair geom1="vial" geom2="holder_bar2"/>
    <pair class="support" geom1="vial_base" geom2="rack_base"/>
    <pair geom1="vial" geom2="rack_bar_x0"/>
    <pair geom1="vial" geom2="rack_bar_x1"/>
    <pair geom1="vial" geom2="rack_bar_x2"/>
    <pair geom1="vial" geom2="rack_bar_y0"/>
    <pair geom1="vial" geom2="rack_bar_y1"/>
    <pair geom1="vial" geom2="rack_bar_y2"/>
    <pair geom1="vial" geom2="rack_bar_y3"/>
    <pair geom1="vial" geom2="rack_bar_y4"/>
    <pair condim="1" class="support" geom1="vial" geom2="table"/>
    <!-- cover with the drawer floor and the machine top (unpacking pad) -->
    <pair class="support" geom1="cover" geom2="drawer_floor"/>
    <pair class="support" geom1="cover" geom2="machine_top"/>
    <pair condim="1" class="support" geom1="cover" geom2="table"/>
    <!-- rack with the cabinet floor, the cabinet top / conveyor (low friction: it is pushed by
         its handle, 17 cm above its base, without tipping) -->
    <pair class="support" geom1="rack_base" geom2="cabinet_floor" friction="0.5 0.5 0.005 0.0001 0.0001"/>
    <pair class="support" geom1="rack_base" geom2="cabinet_top" friction="0.5 0.5 0.005 0.0001 0.0001"/>
    <pair condim="1" class="support" geom1="rack_base" geom2="table"/>
  </contact>

  <actuator>
    <!-- gear = body mass x ACTION_SCALE (set in scene.py), ctrl in [-1, 1]: ctrl 1 = 5 m/s^2 -->
    <motor name="hand_x" joint="hand_x" gear="10" ctrlrange="-1 1"/>
    <motor name="hand_y" joint="hand_y" gear="10" ctrlrange="-1 1"/>
    <motor name="hand_z" joint="hand_z" gear="10" ctrlrange="-1 1"/>
    <!-- finger force in newtons: +1 opens, -1 closes (each finger) -->
    <motor name="finger_left" joint="finger_left" gear="20" ctrlrange="-1 1"/>
    <motor name="finger_right" joint="finger_right" gear="20" ctrlrange="-1 1"/>
  </actuator>

  <sensor>
    <framepos name="grip" objtype="site" objname="grip"/>
    <framepos name="drawer_handle" objtype="site" objname="drawer_handle"/>
    <framepos name="door_handle" objtype="site" objname="door_handle"/>
    <framepos name="rack_handle" objtype="site" objname="rack_handle"/>
    <framepos name="rack_hole" objtype="site" objname="rack_hole"/>
    <framepos name="vial_bottom" objtype="site" objname="vial_bottom"/>
    <framepos name="button" objtype="site" objname="button"/>
    <touch name="finger_left" site="finger_left"/>
    <touch name="finger_right" site="finger_right"/>
  </sensor>
</mujoco>
