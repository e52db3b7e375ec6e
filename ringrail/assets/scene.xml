<!--
  Ring-and-rail trainer scene: base plate, LED, cameras and lights around the PSM.

  The wire (body "rail") and the ring (body "ring", a child of psm_wrist_yaw_link)
  depend on the RailSpec, so ringrail.envs.scene adds them with MjSpec when the
  environment is built, using the default classes defined here. Loading this file
  alone gives the arm over an empty plate.

  Contact filtering: only ring_collision (contype 2, conaffinity 0) and
  wire_collision (contype 0, conaffinity 2) geoms can ever collide, and only with
  each other, so data.ncon counts ring-wire contacts and nothing else.
-->
<mujoco model="ringrail_scene">
  <compiler angle="radian" autolimits="true"/>
  <!-- 2 ms step (500 Hz physics); implicitfast keeps the servo damping stable. -->
  <option timestep="0.002" integrator="implicitfast" cone="elliptic"/>

  <include file="psm.xml"/>

  <statistic center="0 0 0.04" extent="0.25"/>

  <visual>
    <!-- offwidth/offheight are raised by the env to the requested render size. -->
    <global offwidth="640" offheight="480" azimuth="-90" elevation="-35"/>
    <quality shadowsize="4096" offsamples="4"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.5 0.5 0.5" specular="0.1 0.1 0.1"/>
    <map znear="0.01" zfar="50"/>
  </visual>

  <default>
    <default class="scene_visual">
      <geom contype="0" conaffinity="0" group="1" density="0"/>
    </default>
    <default class="ring_visual">
      <geom type="mesh" contype="0" conaffinity="0" group="2" density="0" material="ring_gold"/>
    </default>
    <!-- Ring collision capsules of steel density: MuJoCo gives the ring 1.6 g (each
         capsule's end caps overlap its neighbours', so they count twice; the solid torus
         would be 0.8 g). It is welded to the servoed wrist, where it only adds inertia. -->
    <default class="ring_collision">
      <geom type="capsule" contype="2" conaffinity="0" group="3" density="8000" condim="3"
            friction="0.3 0.005 0.0001" solref="0.004 1" solimp="0.95 0.99 0.0005" rgba="0.9 0.3 0.9 0.5"/>
    </default>
    <default class="wire_visual">
      <geom type="mesh" contype="0" conaffinity="0" group="2" density="0" material="wire_metal"/>
    </default>
    <!-- Wire collision capsules; the rail body is static, so density does not matter. -->
    <default class="wire_collision">
      <geom type="capsule" contype="0" conaffinity="2" group="3" density="0" condim="3"
            friction="0.3 0.005 0.0001" solref="0.004 1" solimp="0.95 0.99 0.0005" rgba="0.3 0.9 0.3 0.5"/>
    </default>
  </default>

  <asset>
    <!-- Plain, non-reflective floor: on a CPU rasteriser (Mesa llvmpipe) a checker texture
         cost ~40 % and a mirror floor ~30 % of the frame time. -->
    <material name="floor_mat" rgba="0.20 0.22 0.25 1"/>
    <material name="plate_mat" rgba="0.16 0.30 0.36 1" specular="0.1"/>
    <material name="ring_gold" rgba="0.95 0.75 0.25 1" specular="0.8" shininess="0.8"/>
    <material name="wire_metal" rgba="0.85 0.85 0.88 1" specular="0.9" shininess="0.9"/>
    <material name="led_mat" rgba="1 1 1 1" emission="0.8"/>
    <material name="led_housing_mat" rgba="0.1 0.1 0.1 1"/>
  </asset>

  <worldbody>
    <light name="key_light" pos="0.2 -0.3 0.8" dir="-0.2 0.3 -0.8" directional="true" diffuse="0.6 0.6 0.6" castshadow="true"/>
    <light name="fill_light" pos="-0.3 0.2 0.6" dir="0.3 -0.2 -0.6" directional="true" diffuse="0.25 0.25 0.25" castshadow="false"/>
    <!-- The plane's third size is its rendering grid spacing: 0.25 m keeps it to 8 x 8 quads. -->
    <geom name="floor" class="scene_visual" type="plane" pos="0 0 -0.02" size="1 1 0.25" material="floor_mat"/>
    <!-- Trainer base plate; its top face is z = 0 (the posts of the wire end there). -->
    <geom name="base_plate" class="scene_visual" type="box" pos="0 0 -0.005" size="0.14 0.10 0.005" material="plate_mat"/>
    <!-- The LED the real trainer lights on ring-wire contact; the env recolours it. -->
    <geom name="led_housing" class="scene_visual" type="cylinder" pos="-0.115 -0.075 0.002" size="0.008 0.002" material="led_housing_mat"/>
    <geom name="led" class="scene_visual" type="sphere" pos="-0.115 -0.075 0.007" size="0.005" material="led_mat" rgba="0.3 0.3 0.3 1"/>
    <!-- Overhead camera like the trainer's, 23 deg off vertical (from the front) so the shaft
         hides little of the wire. -->
    <camera name="overhead" mode="fixed" pos="0 -0.22 0.55" xyaxes="1 0 0  0 0.921 0.390" fovy="26"/>
    <!-- Front-right view at ~30 deg elevation, aimed at the plate's centre. -->
    <camera name="oblique" mode="fixed" pos="0.20 -0.28 0.22" xyaxes="0.813 0.582 0  -0.281 0.393 0.875" fovy="42"/>
  </worldbody>
</mujoco>
