<!--
  dVRK-style Patient Side Manipulator (PSM) with a large-needle-driver-like instrument.

  Kinematics follow the dVRK classic PSM modified Denavit-Hartenberg table (see
  README.md beside this file for provenance). Each body's fixed frame is
  Rx(alpha) Tx(a) Rz(offset) Tz(d) of its DH row (revolute rows) or
  Rx(alpha) Tx(a) Tz(offset) (the prismatic row), and every joint acts about / along
  its body's local z, so body frames coincide with the DH frames:

    row  joint            alpha   a       offset    d        range
    1    psm_yaw     R   +pi/2   0       +pi/2     0        +-1.588 rad
    2    psm_pitch   R   -pi/2   0       -pi/2     0        +-0.925 rad
    3    psm_insert  P   +pi/2   0       -0.4318   q        0 .. 0.240 m
    4    psm_roll    R   0       0       0         0.4162   +-4.538 rad
    5    psm_wrist_pitch R -pi/2 0       -pi/2     0        +-1.396 rad
    6    psm_wrist_yaw R -pi/2   0.0091  -pi/2     0        +-1.396 rad
    tool tip: 0.0102 m along link 6's y axis, tool z (approach) = link 6 y.

  The remote centre of motion (RCM) is the origin of psm_base (site psm_rcm): the
  yaw and pitch hinges and the insertion slide all pass through it, so the
  instrument shaft always does too, as on the real arm's parallelogram.

  Only the ring (added by the environment as a child of psm_wrist_yaw_link) collides;
  every PSM geom is visual (class psm_visual), so the arm can never be the source of
  a contact label.

  Dynamics: link masses are rough estimates; joint armature stands for the reflected
  rotor inertia of the geared motors and dominates the effective inertia, so the
  servos below behave nearly the same over the workspace. Gains are
  kp = I w^2, kv = 2 I w (critically damped) with w ~ 150 rad/s (24 Hz) for the
  effective inertia I of each joint near home; the implicitfast integrator keeps the
  damping stable at a 2 ms step. gravcomp="1" cancels gravity on every link, as the
  dVRK controller does, so the servos hold position with no steady-state sag.
-->
<mujoco model="dvrk_psm">
  <!-- Radians: without this MJCF reads joint ranges in degrees, and psm.xml loaded on its
       own (as a menagerie robot file can be) would get +-1.588 deg instead of rad. -->
  <compiler angle="radian" autolimits="true"/>

  <default>
    <default class="psm">
      <joint limited="true" damping="0.0"/>
      <default class="psm_visual">
        <geom contype="0" conaffinity="0" group="2" density="0" material="psm_grey"/>
      </default>
      <default class="psm_site">
        <site group="4" size="0.002" rgba="1 0.5 0 1"/>
      </default>
    </default>
  </default>

  <asset>
    <material name="psm_grey" rgba="0.72 0.74 0.78 1" specular="0.4" shininess="0.5"/>
    <material name="psm_blue" rgba="0.22 0.36 0.62 1" specular="0.3"/>
    <material name="psm_dark" rgba="0.12 0.12 0.13 1" specular="0.6" shininess="0.8"/>
    <material name="psm_steel" rgba="0.85 0.86 0.88 1" specular="0.9" shininess="0.9"/>
  </asset>

  <worldbody>
    <!-- Placed by the environment: RCM above the middle of the rail, base rotated by
         pi about world z so that, with the shaft vertical, roll 0 points the held
         ring's axis along world +x. -->
    <body name="psm_base" childclass="psm" pos="0 0 0.13" quat="0 0 0 1">
      <site name="psm_rcm" class="psm_site"/>
      <!-- Setup-joint mount, behind the trainer (world +y) at the RCM's height. -->
      <geom name="psm_mount_geom" class="psm_visual" type="box" pos="0 -0.34 0.02" size="0.04 0.03 0.07" material="psm_blue"/>
      <body name="psm_yaw_link" pos="0 0 0" quat="0.5 0.5 -0.5 0.5" gravcomp="1">
        <inertial pos="0 0 0" mass="2.0" diaginertia="0.02 0.02 0.02"/>
        <joint name="psm_yaw" type="hinge" axis="0 0 1" range="-1.588 1.588" armature="0.05"/>
        <!-- Yaw link frame: z = yaw axis (base -y, world +y). Drawn as the link running along
             the yaw axis from the mount to the parallelogram, which it carries. -->
        <geom name="psm_yaw_link_geom" class="psm_visual" type="capsule" fromto="0 0 0.15  0 0 0.31" size="0.018" material="psm_blue"/>
        <body name="psm_pitch_link" pos="0 0 0" quat="0.5 -0.5 -0.5 -0.5" gravcomp="1">
          <inertial pos="0 0 0" mass="2.0" diaginertia="0.02 0.02 0.02"/>
          <joint name="psm_pitch" type="hinge" axis="0 0 1" range="-0.925 0.925" armature="0.05"/>
          <!-- Pitch link frame: z = pitch axis, y = up the shaft, x = towards the mount. The
               parallelogram's back beam runs parallel to the shaft 0.15 m behind it. -->
          <geom name="psm_pitch_beam_geom" class="psm_visual" type="capsule" fromto="0.15 0.0 0  0.15 0.40 0" size="0.014" material="psm_blue"/>
          <geom name="psm_pitch_strut_geom" class="psm_visual" type="capsule" fromto="0.15 0.40 0  0.03 0.40 0" size="0.009" material="psm_blue"/>
          <geom name="psm_pitch_foot_geom" class="psm_visual" type="sphere" pos="0.15 0 0" size="0.022" material="psm_blue"/>
          <!-- Cannula: the port the shaft slides through, centred on the RCM. -->
          <geom name="psm_cannula_geom" class="psm_visual" type="cylinder" fromto="0 -0.005 0  0 0.06 0" size="0.0055" material="psm_dark"/>
          <body name="psm_insertion_link" pos="0 0.4318 0" quat="0.707107 0.707107 0 0" gravcomp="1">
            <inertial pos="0 0 0" mass="0.5" diaginertia="0.002 0.002 0.001"/>
            <joint name="psm_insert" type="slide" axis="0 0 1" range="0 0.240" armature="2.0"/>
            <!-- Carriage and instrument housing; local z points down the shaft. -->
            <geom name="psm_housing_geom" class="psm_visual" type="box" pos="0.015 0 -0.035" size="0.03 0.022 0.035" material="psm_grey"/>
            <body name="psm_roll_link" pos="0 0 0.4162" gravcomp="1">
              <inertial pos="0 0 -0.2" mass="0.1" diaginertia="0.0015 0.0015 0.00001"/>
              <joint name="psm_roll" type="hinge" axis="0 0 1" range="-4.538 4.538" armature="0.0002"/>
              <!-- Instrument shaft (8 mm diameter) from the wrist back to the housing. -->
              <geom name="psm_shaft_geom" class="psm_visual" type="cylinder" fromto="0 0 -0.4162  0 0 -0.002" size="0.004" material="psm_dark"/>
              <body name="psm_wrist_pitch_link" pos="0 0 0" quat="0.5 -0.5 -0.5 -0.5" gravcomp="1">
                <inertial pos="0.004 0 0" mass="0.005" diaginertia="1e-7 1e-7 1e-7"/>
                <joint name="psm_wrist_pitch" type="hinge" axis="0 0 1" range="-1.396 1.396" armature="0.0002"/>
                <geom name="psm_wrist_pitch_geom" class="psm_visual" type="cylinder" fromto="0 0 -0.0035  0 0 0.0035" size="0.0035" material="psm_steel"/>
                <geom name="psm_wrist_link_geom" class="psm_visual" type="capsule" fromto="0 0 0  0.0091 0 0" size="0.002" material="psm_steel"/>
                <body name="psm_wrist_yaw_link" pos="0.0091 0 0" quat="0.5 -0.5 -0.5 -0.5" gravcomp="1">
                  <inertial pos="0 0.004 0" mass="0.003" diaginertia="1e-7 1e-7 1e-7"/>
                  <joint name="psm_wrist_yaw" type="hinge" axis="0 0 1" range="-1.396 1.396" armature="0.0002"/>
                  <geom name="psm_clevis_geom" class="psm_visual" type="cylinder" fromto="0 0 -0.0025  0 0 0.0025" size="0.0025" material="psm_steel"/>
                  <site name="psm_tool_tip" class="psm_site" pos="0 0.0102 0" quat="0.5 -0.5 0.5 0.5"/>
                  <!-- Two jaws about the wrist-yaw axis, held closed on the ring's tube. -->
                  <body name="psm_jaw_left" gravcomp="1">
                    <inertial pos="0 0.005 0" mass="0.001" diaginertia="1e-8 1e-8 1e-8"/>
                    <joint name="psm_jaw_left" type="hinge" axis="0 0 -1" range="-0.2 0.8" armature="0.00005"/>
                    <geom name="psm_jaw_left_geom" class="psm_visual" type="box" pos="-0.0012 0.0058 0" size="0.0006 0.0050 0.0014" material="psm_steel"/>
                  </body>
                  <body name="psm_jaw_right" gravcomp="1">
                    <inertial pos="0 0.005 0" mass="0.001" diaginertia="1e-8 1e-8 1e-8"/>
                    <joint name="psm_jaw_right" type="hinge" axis="0 0 1" range="-0.2 0.8" armature="0.00005"/>
                    <geom name="psm_jaw_right_geom" class="psm_visual" type="box" pos="0.0012 0.0058 0" size="0.0006 0.0050 0.0014" material="psm_steel"/>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <!-- Position servos with velocity feed-forward: each arm joint has an integrated-velocity
         servo (stiffness kp; ctrl = the reference velocity v_ref, which MuJoCo integrates
         into the reference position q_ref, its act) and a velocity actuator (damping kv,
         ctrl = v_ref too), i.e. force = kp (q_ref - q) + kv (v_ref - qdot), as the dVRK's
         PID with feed-forward. The environment sets v_ref once per control step within the
         speed limits below; the reference then moves inside MuJoCo, substep by substep.
         See the header for how kp and kv were chosen. The reference's range is the
         joint's range (inheritrange): the limits are written once, on the joints.
         forcerange is left open. -->
    <intvelocity name="psm_yaw_servo" joint="psm_yaw" kp="3400" inheritrange="1"/>
    <intvelocity name="psm_pitch_servo" joint="psm_pitch" kp="2900" inheritrange="1"/>
    <intvelocity name="psm_insert_servo" joint="psm_insert" kp="58700" inheritrange="1"/>
    <intvelocity name="psm_roll_servo" joint="psm_roll" kp="4.7" inheritrange="1"/>
    <intvelocity name="psm_wrist_pitch_servo" joint="psm_wrist_pitch" kp="4.5" inheritrange="1"/>
    <intvelocity name="psm_wrist_yaw_servo" joint="psm_wrist_yaw" kp="4.5" inheritrange="1"/>
    <position name="psm_jaw_left_servo" joint="psm_jaw_left" kp="1.1" kv="0.015" inheritrange="1"/>
    <position name="psm_jaw_right_servo" joint="psm_jaw_right" kp="1.1" kv="0.015" inheritrange="1"/>
    <velocity name="psm_yaw_damper" joint="psm_yaw" kv="45"/>
    <velocity name="psm_pitch_damper" joint="psm_pitch" kv="39"/>
    <velocity name="psm_insert_damper" joint="psm_insert" kv="783"/>
    <velocity name="psm_roll_damper" joint="psm_roll" kv="0.063"/>
    <velocity name="psm_wrist_pitch_damper" joint="psm_wrist_pitch" kv="0.06"/>
    <velocity name="psm_wrist_yaw_damper" joint="psm_wrist_yaw" kv="0.06"/>
  </actuator>

  <custom>
    <!-- Joint speed limits of the dVRK PSM (yaw, pitch, insertion, roll, wrist pitch, wrist
         yaw; rad/s or m/s, rad/s^2 or m/s^2): the joint-trajectory limits v_max / a_max of
         sawIntuitiveResearchKit's mtsIntuitiveResearchKitPSM.cpp (90 deg/s, 0.2 m/s,
         3 x 360 deg/s; 90 deg/s^2, 0.2 m/s^2, 2 x 360 deg/s^2). See README.md. -->
    <numeric name="psm_velocity_limit" data="1.5707963 1.5707963 0.2 18.849556 18.849556 18.849556"/>
    <numeric name="psm_acceleration_limit" data="1.5707963 1.5707963 0.2 12.566371 12.566371 12.566371"/>
  </custom>

  <keyframe>
    <!-- Shaft vertical, wrist straight, 0.1 m inserted, jaws closed on a 1 mm tube. -->
    <key name="home" qpos="0 0 0.1 0 0 0 0.12 0.12" act="0 0 0.1 0 0 0" ctrl="0 0 0 0 0 0 0.12 0.12 0 0 0 0 0 0"/>
  </keyframe>
</mujoco>
