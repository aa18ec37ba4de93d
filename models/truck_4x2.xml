<!--
  4x2 long-haul tractor, 7-DOF ride model (chassis heave/pitch/roll, heave and roll of each
  solid axle). mujoco_menagerie conventions: default classes by role, every element named
  <part>_<axle>_<side>, keyframe "static" = static ride height.

  The numbers below are those of the `unladen` preset (truckroad_sim.vehicle.preset("unladen"));
  truckroad_sim.vehicle.build_model() overwrites every parameter-dependent number through
  mujoco.MjSpec for other presets. Sources and assumptions of every number: models/README.md.
  Units: SI (m, kg, s, N, Pa, rad).

  Modelling choices (measured by prototypes, see README):
  - the truck does not move in x; the road enters as the ctrl of the four tyre actuators
    ("shaker rig"), rear wheels see the road delayed by wheelbase / speed;
  - suspension, tyre and sensor displacements are fixed tendons, i.e. linear combinations
    of the joint coordinates (classical linear ride-model kinematics), zero at qpos = 0;
  - tyres are clipped linear springs (lift-off), dampers are one-sided affine actuators,
    bump stops are clipped ReLU pieces, air bellows are polytropic, fitted as ReLU pieces of
    integrator actuators sharing the charge act = C / (p_atm V0^n).
  World frame: x forward from the rear axle centre on the road, y left, z up.
-->
<mujoco model="truck_4x2">
  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>
  <!-- implicitfast at 1 ms: 0.8 % RMS error in suspension deflection (convergence study in
       models/README.md); contacts are not used at all. -->
  <option timestep="0.001" integrator="implicitfast" gravity="0 0 -9.80665">
    <flag contact="disable" constraint="disable"/>
  </option>

  <default>
    <default class="truck">
      <geom contype="0" conaffinity="0" group="2"/>
      <joint damping="0" armature="0" limited="false"/>
      <default class="visual_body">
        <geom type="box" rgba="0.75 0.1 0.1 1"/>
      </default>
      <default class="visual_frame">
        <geom type="box" rgba="0.2 0.2 0.2 1"/>
      </default>
      <default class="visual_axle">
        <geom type="capsule" rgba="0.3 0.3 0.35 1"/>
      </default>
      <default class="visual_wheel">
        <geom type="cylinder" euler="1.5707963 0 0" rgba="0.08 0.08 0.08 1"/>
      </default>
      <default class="visual_bellows">
        <geom type="cylinder" rgba="0.1 0.1 0.1 1"/>
      </default>
      <!-- F = kt (road - x_tyre + d_static) - ct v, clipped to [0, big]: lift-off built in. -->
      <default class="tyre">
        <general gaintype="fixed" biastype="affine" ctrllimited="false" forcelimited="true"/>
      </default>
      <!-- F = F_design - k x (unclipped linear spring). -->
      <default class="leaf">
        <general gainprm="0" biastype="affine" ctrllimited="false"/>
      </default>
      <!-- One side of an asymmetric damper: F = -c v clipped to one sign. -->
      <default class="damper">
        <general gainprm="0" biastype="affine" ctrllimited="false" forcelimited="true"/>
      </default>
      <!-- ReLU piece of a bump stop / rebound stop: F = bias clipped to one sign. -->
      <default class="stop">
        <general gainprm="0" biastype="affine" ctrllimited="false" forcelimited="true"/>
      </default>
      <!-- Bellows piece: F = act * g_i max(0, k_i - e); act = charge, d(act)/dt = ctrl (valve). -->
      <default class="bellows_piece">
        <general dyntype="integrator" gaintype="affine" biastype="none" ctrllimited="false"
                 forcelimited="true" actlimited="true" actrange="0.05 20"/>
      </default>
      <!-- Bellows affine part: F = act (g0 + g1 e), unclipped. -->
      <default class="bellows_affine">
        <general dyntype="integrator" gaintype="affine" biastype="none" ctrllimited="false"
                 actlimited="true" actrange="0.05 20"/>
      </default>
      <!-- Atmospheric term: F = -p_atm A(e) = -p_atm (A0 + a1 e). -->
      <default class="bellows_atm">
        <general gainprm="0" biastype="affine" ctrllimited="false"/>
      </default>
    </default>
  </default>

  <worldbody>
    <!-- Sprung mass: tractor chassis (+ kingpin load as a rigidly attached point mass).
         mass = (front_axle_load - unsprung_front) + (rear_axle_load - unsprung_rear)
              = (5000 - 650) + (2600 - 1200) = 5750 kg;
         CoM ahead of rear axle x_cm = wheelbase * sprung_front / mass = 2.79913 m;
         body frame at x = wheelbase / 2, hinges through the CoM (pos = x_cm - wheelbase / 2). -->
    <body name="chassis" childclass="truck" pos="1.85 0 1">
      <inertial pos="0.94913043 0 0" mass="5750" diaginertia="4000 13000 14000"/>
      <joint name="heave_chassis" type="slide" axis="0 0 1"/>
      <joint name="pitch_chassis" type="hinge" axis="0 1 0" pos="0.94913043 0 0"/>
      <joint name="roll_chassis" type="hinge" axis="1 0 0" pos="0.94913043 0 0"/>
      <site name="cm_chassis" pos="0.94913043 0 0" size="0.05"/>
      <site name="seat_driver" pos="2.05 0.5 1.0" size="0.05"/>
      <geom name="rail_chassis_left" class="visual_frame" pos="0.2 0.43 -0.1" size="3.2 0.05 0.15"/>
      <geom name="rail_chassis_right" class="visual_frame" pos="0.2 -0.43 -0.1" size="3.2 0.05 0.15"/>
      <geom name="cab_chassis" class="visual_body" pos="2.45 0 1.1" size="0.9 1.22 1.2"/>
      <geom name="fifthwheel_chassis" class="visual_frame" pos="-1.3 0 0.1" size="0.45 0.45 0.04"/>
      <geom name="bellows_rear_left" class="visual_bellows" pos="-2.15 0.625 -0.35" size="0.13 0.12"/>
      <geom name="bellows_rear_right" class="visual_bellows" pos="-2.15 -0.625 -0.35" size="0.13 0.12"/>
    </body>
    <!-- Front solid axle (unsprung 650 kg); z = tyre radius - static tyre deflection
         = 0.538 - 0.0272407 m, deflection = tyre load / kt. -->
    <body name="axle_front" childclass="truck" pos="3.7 0 0.51075931">
      <inertial pos="0 0 0" mass="650" diaginertia="400 400 40"/>
      <joint name="heave_front" type="slide" axis="0 0 1"/>
      <joint name="roll_front" type="hinge" axis="1 0 0"/>
      <site name="cm_axle_front" size="0.05"/>
      <geom name="beam_axle_front" class="visual_axle" fromto="0 0.925 0 0 -0.925 0" size="0.07"/>
      <geom name="wheel_front_left" class="visual_wheel" pos="0 1.025 0" size="0.538 0.16"/>
      <geom name="wheel_front_right" class="visual_wheel" pos="0 -1.025 0" size="0.538 0.16"/>
    </body>
    <!-- Rear solid axle (unsprung 1200 kg); z = tyre radius - static tyre deflection
         = 0.506 - 0.00749920 m, deflection = tyre load / kt. -->
    <body name="axle_rear" childclass="truck" pos="0 0 0.4985008">
      <inertial pos="0 0 0" mass="1200" diaginertia="700 700 70"/>
      <joint name="heave_rear" type="slide" axis="0 0 1"/>
      <joint name="roll_rear" type="hinge" axis="1 0 0"/>
      <site name="cm_axle_rear" size="0.05"/>
      <geom name="beam_axle_rear" class="visual_axle" fromto="0 0.81 0 0 -0.81 0" size="0.07"/>
      <geom name="wheel_inner_rear_left" class="visual_wheel" pos="0 0.74 0" size="0.506 0.155"/>
      <geom name="wheel_outer_rear_left" class="visual_wheel" pos="0 1.08 0" size="0.506 0.155"/>
      <geom name="wheel_inner_rear_right" class="visual_wheel" pos="0 -0.74 0" size="0.506 0.155"/>
      <geom name="wheel_outer_rear_right" class="visual_wheel" pos="0 -1.08 0" size="0.506 0.155"/>
    </body>
  </worldbody>

  <tendon>
    <!-- Fixed tendons: displacement from qpos = 0 (static geometry). Suspension extension at lateral
         position y of axle a: heave_chassis - (x_a - x_cm) pitch + y roll - heave_a - y roll_a. -->
    <!-- leaf spring extension at y = +0.45 m (spring spacing / 2) -->
    <fixed name="spring_front_left">
      <joint joint="heave_chassis" coef="1"/>
      <joint joint="pitch_chassis" coef="-0.90086957"/>
      <joint joint="roll_chassis" coef="0.45"/>
      <joint joint="heave_front" coef="-1"/>
      <joint joint="roll_front" coef="-0.45"/>
    </fixed>
    <!-- damper extension at the spring position -->
    <fixed name="damper_front_left">
      <joint joint="heave_chassis" coef="1"/>
      <joint joint="pitch_chassis" coef="-0.90086957"/>
      <joint joint="roll_chassis" coef="0.45"/>
      <joint joint="heave_front" coef="-1"/>
      <joint joint="roll_front" coef="-0.45"/>
    </fixed>
    <!-- bump-stop / rebound-stop travel at the spring position -->
    <fixed name="bumpstop_front_left">
      <joint joint="heave_chassis" coef="1"/>
      <joint joint="pitch_chassis" coef="-0.90086957"/>
      <joint joint="roll_chassis" coef="0.45"/>
      <joint joint="heave_front" coef="-1"/>
      <joint joint="roll_front" coef="-0.45"/>
    </fixed>
    <!-- wheel-centre height at y = track_front / 2 = +1.025 m -->
    <fixed name="tyre_front_left">
      <joint joint="heave_front" coef="1"/>
      <joint joint="roll_front" coef="1.025"/>
    </fixed>
    <!-- leaf spring extension at y = -0.45 m (spring spacing / 2) -->
    <fixed name="spring_front_right">
      <joint joint="heave_chassis" coef="1"/>
      <joint joint="pitch_chassis" coef="-0.90086957"/>
      <joint joint="roll_chassis" coef="-0.45"/>
      <joint joint="heave_front" coef="-1"/>
      <joint joint="roll_front" coef="0.45"/>
    </fixed>
    <!-- damper extension at the spring position -->
    <fixed name="damper_front_right">
      <joint joint="heave_chassis" coef="1"/>
      <joint joint="pitch_chassis" coef="-0.90086957"/>
      <joint joint="roll_chassis" coef="-0.45"/>
      <joint joint="heave_front" coef="-1"/>
      <joint joint="roll_front" coef="0.45"/>
    </fixed>
    <!-- bump-stop / rebound-stop travel at the spring position -->
    <fixed name="bumpstop_front_right">
      <joint joint="heave_chassis" coef="1"/>
      <joint joint="pitch_chassis" coef="-0.90086957"/>
      <joint joint="roll_chassis" coef="-0.45"/>
      <joint joint="heave_front" coef="-1"/>
      <joint joint="roll_front" coef="0.45"/>
    </fixed>
    <!-- wheel-centre height at y = track_front / 2 = -1.025 m -->
    <fixed name="tyre_front_right">
      <joint joint="heave_front" coef="1"/>
      <joint joint="roll_front" coef="-1.025"/>
    </fixed>
    <!-- bellows extension = lever ratio 1.5 x suspension extension at y = +0.625 m -->
    <fixed name="bellows_rear_left">
      <joint joint="heave_chassis" coef="1.5"/>
      <joint joint="pitch_chassis" coef="4.1986957"/>
      <joint joint="roll_chassis" coef="0.9375"/>
      <joint joint="heave_rear" coef="-1.5"/>
      <joint joint="roll_rear" coef="-0.9375"/>
    </fixed>
    <!-- damper extension at the bellows position -->
    <fixed name="damper_rear_left">
      <joint joint="heave_chassis" coef="1"/>
      <joint joint="pitch_chassis" coef="2.7991304"/>
      <joint joint="roll_chassis" coef="0.625"/>
      <joint joint="heave_rear" coef="-1"/>
      <joint joint="roll_rear" coef="-0.625"/>
    </fixed>
    <!-- bump-stop / rebound-stop travel at the bellows position -->
    <fixed name="bumpstop_rear_left">
      <joint joint="heave_chassis" coef="1"/>
      <joint joint="pitch_chassis" coef="2.7991304"/>
      <joint joint="roll_chassis" coef="0.625"/>
      <joint joint="heave_rear" coef="-1"/>
      <joint joint="roll_rear" coef="-0.625"/>
    </fixed>
    <!-- dual-pair centre height at y = track_rear / 2 = +0.91 m -->
    <fixed name="tyre_rear_left">
      <joint joint="heave_rear" coef="1"/>
      <joint joint="roll_rear" coef="0.91"/>
    </fixed>
    <!-- bellows extension = lever ratio 1.5 x suspension extension at y = -0.625 m -->
    <fixed name="bellows_rear_right">
      <joint joint="heave_chassis" coef="1.5"/>
      <joint joint="pitch_chassis" coef="4.1986957"/>
      <joint joint="roll_chassis" coef="-0.9375"/>
      <joint joint="heave_rear" coef="-1.5"/>
      <joint joint="roll_rear" coef="0.9375"/>
    </fixed>
    <!-- damper extension at the bellows position -->
    <fixed name="damper_rear_right">
      <joint joint="heave_chassis" coef="1"/>
      <joint joint="pitch_chassis" coef="2.7991304"/>
      <joint joint="roll_chassis" coef="-0.625"/>
      <joint joint="heave_rear" coef="-1"/>
      <joint joint="roll_rear" coef="0.625"/>
    </fixed>
    <!-- bump-stop / rebound-stop travel at the bellows position -->
    <fixed name="bumpstop_rear_right">
      <joint joint="heave_chassis" coef="1"/>
      <joint joint="pitch_chassis" coef="2.7991304"/>
      <joint joint="roll_chassis" coef="-0.625"/>
      <joint joint="heave_rear" coef="-1"/>
      <joint joint="roll_rear" coef="0.625"/>
    </fixed>
    <!-- dual-pair centre height at y = track_rear / 2 = -0.91 m -->
    <fixed name="tyre_rear_right">
      <joint joint="heave_rear" coef="1"/>
      <joint joint="roll_rear" coef="-0.91"/>
    </fixed>
    <!-- level sensor: left frame rail (y = 0.43 m) to rear axle, as in the thesis -->
    <fixed name="level_rear_left">
      <joint joint="heave_chassis" coef="1"/>
      <joint joint="pitch_chassis" coef="2.7991304"/>
      <joint joint="roll_chassis" coef="0.43"/>
      <joint joint="heave_rear" coef="-1"/>
      <joint joint="roll_rear" coef="-0.43"/>
    </fixed>
  </tendon>

  <actuator>
    <!-- front_left: tyre kt = 900000 N/m, static deflection d = 0.02725 m; bias = (kt d, -kt, -ct). -->
    <general name="tyre_front_left" class="tyre" tendon="tyre_front_left" gainprm="900000" biasprm="24516.625 -900000 -0" forcerange="0 1e+09"/>
    <!-- leaf: F = F_design - k x, F_design = 21336.8 N, k = 300000 N/m -->
    <general name="leaf_front_left" class="leaf" tendon="spring_front_left" biasprm="21329.46375 -300000 0"/>
    <!-- damper: rebound 18000, compression 6000 Ns/m, no knee; pieces: c_lo = ratio c with
         unbounded one-sided range, knee piece (c - c_lo) capped at (c - c_lo) v_knee. -->
    <general name="damper_rebound_front_left" class="damper" tendon="damper_front_left" biasprm="0 0 -18000" forcerange="-1e+09 0"/>
    <general name="damper_rebound_knee_front_left" class="damper" tendon="damper_front_left" biasprm="0 0 -0" forcerange="-1 0"/>
    <general name="damper_compression_front_left" class="damper" tendon="damper_front_left" biasprm="0 0 -6000" forcerange="0 1e+09"/>
    <general name="damper_compression_knee_front_left" class="damper" tendon="damper_front_left" biasprm="0 0 -0" forcerange="0 1"/>
    <!-- bump stop: gap 0.075 m, piece i: F = rate_i max(0, -x - gap - onset_i); bias = (-rate_i (gap + onset_i), -rate_i, 0);
         rebound stop: F = -k max(0, x - 0.1). -->
    <general name="bumpstop_1_front_left" class="stop" tendon="bumpstop_front_left" biasprm="-75000 -1e+06 0" forcerange="0 1e+09"/>
    <general name="bumpstop_2_front_left" class="stop" tendon="bumpstop_front_left" biasprm="-255000 -3e+06 0" forcerange="0 1e+09"/>
    <general name="bumpstop_3_front_left" class="stop" tendon="bumpstop_front_left" biasprm="-760000 -8e+06 0" forcerange="0 1e+09"/>
    <general name="rebound_front_left" class="stop" tendon="bumpstop_front_left" biasprm="1e+06 -1e+07 0" forcerange="-1e+09 0"/>
    <!-- front_right: tyre kt = 900000 N/m, static deflection d = 0.02725 m; bias = (kt d, -kt, -ct). -->
    <general name="tyre_front_right" class="tyre" tendon="tyre_front_right" gainprm="900000" biasprm="24516.625 -900000 -0" forcerange="0 1e+09"/>
    <!-- leaf: F = F_design - k x, F_design = 21336.8 N, k = 300000 N/m -->
    <general name="leaf_front_right" class="leaf" tendon="spring_front_right" biasprm="21329.46375 -300000 0"/>
    <!-- damper: rebound 18000, compression 6000 Ns/m, no knee; pieces: c_lo = ratio c with
         unbounded one-sided range, knee piece (c - c_lo) capped at (c - c_lo) v_knee. -->
    <general name="damper_rebound_front_right" class="damper" tendon="damper_front_right" biasprm="0 0 -18000" forcerange="-1e+09 0"/>
    <general name="damper_rebound_knee_front_right" class="damper" tendon="damper_front_right" biasprm="0 0 -0" forcerange="-1 0"/>
    <general name="damper_compression_front_right" class="damper" tendon="damper_front_right" biasprm="0 0 -6000" forcerange="0 1e+09"/>
    <general name="damper_compression_knee_front_right" class="damper" tendon="damper_front_right" biasprm="0 0 -0" forcerange="0 1"/>
    <!-- bump stop: gap 0.075 m, piece i: F = rate_i max(0, -x - gap - onset_i); bias = (-rate_i (gap + onset_i), -rate_i, 0);
         rebound stop: F = -k max(0, x - 0.1). -->
    <general name="bumpstop_1_front_right" class="stop" tendon="bumpstop_front_right" biasprm="-75000 -1e+06 0" forcerange="0 1e+09"/>
    <general name="bumpstop_2_front_right" class="stop" tendon="bumpstop_front_right" biasprm="-255000 -3e+06 0" forcerange="0 1e+09"/>
    <general name="bumpstop_3_front_right" class="stop" tendon="bumpstop_front_right" biasprm="-760000 -8e+06 0" forcerange="0 1e+09"/>
    <general name="rebound_front_right" class="stop" tendon="bumpstop_front_right" biasprm="1e+06 -1e+07 0" forcerange="-1e+09 0"/>
    <!-- rear_left: tyre kt = 1.7e+06 N/m, static deflection d = 0.00750176 m; bias = (kt d, -kt, -ct). -->
    <general name="tyre_rear_left" class="tyre" tendon="tyre_rear_left" gainprm="1.7e+06" biasprm="12748.645 -1700000 -0" forcerange="0 1e+09"/>
    <!-- damper: rebound 25000, compression 8000 Ns/m, knee 0.2 m/s, slope above x0.4; pieces: c_lo = ratio c with
         unbounded one-sided range, knee piece (c - c_lo) capped at (c - c_lo) v_knee. -->
    <general name="damper_rebound_rear_left" class="damper" tendon="damper_rear_left" biasprm="0 0 -10000" forcerange="-1e+09 0"/>
    <general name="damper_rebound_knee_rear_left" class="damper" tendon="damper_rear_left" biasprm="0 0 -15000" forcerange="-3000 0"/>
    <general name="damper_compression_rear_left" class="damper" tendon="damper_rear_left" biasprm="0 0 -3200" forcerange="0 1e+09"/>
    <general name="damper_compression_knee_rear_left" class="damper" tendon="damper_rear_left" biasprm="0 0 -4800" forcerange="0 960"/>
    <!-- bump stop: gap 0.075 m, piece i: F = rate_i max(0, -x - gap - onset_i); bias = (-rate_i (gap + onset_i), -rate_i, 0);
         rebound stop: F = -k max(0, x - 0.1). -->
    <general name="bumpstop_1_rear_left" class="stop" tendon="bumpstop_rear_left" biasprm="-75000 -1e+06 0" forcerange="0 1e+09"/>
    <general name="bumpstop_2_rear_left" class="stop" tendon="bumpstop_rear_left" biasprm="-255000 -3e+06 0" forcerange="0 1e+09"/>
    <general name="bumpstop_3_rear_left" class="stop" tendon="bumpstop_rear_left" biasprm="-760000 -8e+06 0" forcerange="0 1e+09"/>
    <general name="rebound_rear_left" class="stop" tendon="bumpstop_rear_left" biasprm="1e+06 -1e+07 0" forcerange="-1e+09 0"/>
    <!-- rear_right: tyre kt = 1.7e+06 N/m, static deflection d = 0.00750176 m; bias = (kt d, -kt, -ct). -->
    <general name="tyre_rear_right" class="tyre" tendon="tyre_rear_right" gainprm="1.7e+06" biasprm="12748.645 -1700000 -0" forcerange="0 1e+09"/>
    <!-- damper: rebound 25000, compression 8000 Ns/m, knee 0.2 m/s, slope above x0.4; pieces: c_lo = ratio c with
         unbounded one-sided range, knee piece (c - c_lo) capped at (c - c_lo) v_knee. -->
    <general name="damper_rebound_rear_right" class="damper" tendon="damper_rear_right" biasprm="0 0 -10000" forcerange="-1e+09 0"/>
    <general name="damper_rebound_knee_rear_right" class="damper" tendon="damper_rear_right" biasprm="0 0 -15000" forcerange="-3000 0"/>
    <general name="damper_compression_rear_right" class="damper" tendon="damper_rear_right" biasprm="0 0 -3200" forcerange="0 1e+09"/>
    <general name="damper_compression_knee_rear_right" class="damper" tendon="damper_rear_right" biasprm="0 0 -4800" forcerange="0 960"/>
    <!-- bump stop: gap 0.075 m, piece i: F = rate_i max(0, -x - gap - onset_i); bias = (-rate_i (gap + onset_i), -rate_i, 0);
         rebound stop: F = -k max(0, x - 0.1). -->
    <general name="bumpstop_1_rear_right" class="stop" tendon="bumpstop_rear_right" biasprm="-75000 -1e+06 0" forcerange="0 1e+09"/>
    <general name="bumpstop_2_rear_right" class="stop" tendon="bumpstop_rear_right" biasprm="-255000 -3e+06 0" forcerange="0 1e+09"/>
    <general name="bumpstop_3_rear_right" class="stop" tendon="bumpstop_rear_right" biasprm="-760000 -8e+06 0" forcerange="0 1e+09"/>
    <general name="rebound_rear_right" class="stop" tendon="bumpstop_rear_right" biasprm="1e+06 -1e+07 0" forcerange="-1e+09 0"/>
    <!-- Rear air bellows: F = act C_ref f(e) - p_atm A(e), f = A / V^n, A = A0 + a1 e, V = V0 + A0 e + a1 e^2 / 2,
         A0 = 0.0455 m^2, a1 = -0.02 m^2/m, V0 = 0.0108477 m^3 (calibrated: thesis ks = 297.49 N/mm at the wheel),
         n = 1.38, C_ref = p_atm V0^n. C_ref f(e) fitted with 12 ReLU pieces (truckroad_sim.vehicle.bellows.fit_bellows,
         free knots, value and slope pinned at e = 0): gainprm of piece i = (g_i k_i, -g_i, 0).
         Static charge act = (F_static + p_atm A0) / (C_ref f(0)) = 1.993 for 4578 N. -->
    <general name="bellows_00_rear_left" class="bellows_piece" tendon="bellows_rear_left" gainprm="-10727.99551 -76189.39019 0" forcerange="0 1e+09"/>
    <general name="bellows_01_rear_left" class="bellows_piece" tendon="bellows_rear_left" gainprm="-7626.294998 -58147.53036 0" forcerange="0 1e+09"/>
    <general name="bellows_02_rear_left" class="bellows_piece" tendon="bellows_rear_left" gainprm="-5829.220347 -48830.29803 0" forcerange="0 1e+09"/>
    <general name="bellows_03_rear_left" class="bellows_piece" tendon="bellows_rear_left" gainprm="-4132.858019 -39318.54482 0" forcerange="0 1e+09"/>
    <general name="bellows_04_rear_left" class="bellows_piece" tendon="bellows_rear_left" gainprm="-2700.769226 -30967.71237 0" forcerange="0 1e+09"/>
    <general name="bellows_05_rear_left" class="bellows_piece" tendon="bellows_rear_left" gainprm="-1442.680583 -21992.29757 0" forcerange="0 1e+09"/>
    <general name="bellows_06_rear_left" class="bellows_piece" tendon="bellows_rear_left" gainprm="-637.643253 -15434.34539 0" forcerange="0 1e+09"/>
    <general name="bellows_07_rear_left" class="bellows_piece" tendon="bellows_rear_left" gainprm="-137.1176268 -10340.23341 0" forcerange="0 1e+09"/>
    <general name="bellows_08_rear_left" class="bellows_piece" tendon="bellows_rear_left" gainprm="92.88712522 -7369.91669 0" forcerange="0 1e+09"/>
    <general name="bellows_09_rear_left" class="bellows_piece" tendon="bellows_rear_left" gainprm="266.8053086 -5668.54189 0" forcerange="0 1e+09"/>
    <general name="bellows_10_rear_left" class="bellows_piece" tendon="bellows_rear_left" gainprm="322.8850525 -3878.070909 0" forcerange="0 1e+09"/>
    <general name="bellows_11_rear_left" class="bellows_piece" tendon="bellows_rear_left" gainprm="331.1769789 -2734.398549 0" forcerange="0 1e+09"/>
    <general name="bellows_affine_rear_left" class="bellows_affine" tendon="bellows_rear_left" gainprm="3596.533254 -9069.776644 0"/>
    <general name="bellows_atm_rear_left" class="bellows_atm" tendon="bellows_rear_left" biasprm="-4610.2875 2026.5 0"/>
    <general name="bellows_00_rear_right" class="bellows_piece" tendon="bellows_rear_right" gainprm="-10727.99551 -76189.39019 0" forcerange="0 1e+09"/>
    <general name="bellows_01_rear_right" class="bellows_piece" tendon="bellows_rear_right" gainprm="-7626.294998 -58147.53036 0" forcerange="0 1e+09"/>
    <general name="bellows_02_rear_right" class="bellows_piece" tendon="bellows_rear_right" gainprm="-5829.220347 -48830.29803 0" forcerange="0 1e+09"/>
    <general name="bellows_03_rear_right" class="bellows_piece" tendon="bellows_rear_right" gainprm="-4132.858019 -39318.54482 0" forcerange="0 1e+09"/>
    <general name="bellows_04_rear_right" class="bellows_piece" tendon="bellows_rear_right" gainprm="-2700.769226 -30967.71237 0" forcerange="0 1e+09"/>
    <general name="bellows_05_rear_right" class="bellows_piece" tendon="bellows_rear_right" gainprm="-1442.680583 -21992.29757 0" forcerange="0 1e+09"/>
    <general name="bellows_06_rear_right" class="bellows_piece" tendon="bellows_rear_right" gainprm="-637.643253 -15434.34539 0" forcerange="0 1e+09"/>
    <general name="bellows_07_rear_right" class="bellows_piece" tendon="bellows_rear_right" gainprm="-137.1176268 -10340.23341 0" forcerange="0 1e+09"/>
    <general name="bellows_08_rear_right" class="bellows_piece" tendon="bellows_rear_right" gainprm="92.88712522 -7369.91669 0" forcerange="0 1e+09"/>
    <general name="bellows_09_rear_right" class="bellows_piece" tendon="bellows_rear_right" gainprm="266.8053086 -5668.54189 0" forcerange="0 1e+09"/>
    <general name="bellows_10_rear_right" class="bellows_piece" tendon="bellows_rear_right" gainprm="322.8850525 -3878.070909 0" forcerange="0 1e+09"/>
    <general name="bellows_11_rear_right" class="bellows_piece" tendon="bellows_rear_right" gainprm="331.1769789 -2734.398549 0" forcerange="0 1e+09"/>
    <general name="bellows_affine_rear_right" class="bellows_affine" tendon="bellows_rear_right" gainprm="3596.533254 -9069.776644 0"/>
    <general name="bellows_atm_rear_right" class="bellows_atm" tendon="bellows_rear_right" biasprm="-4610.2875 2026.5 0"/>
  </actuator>

  <sensor>
    <!-- Suspension extension per corner [m] (+ rebound), level sensor, bellows extension, wheel heights. -->
    <tendonpos name="extension_front_left" tendon="damper_front_left"/>
    <tendonpos name="extension_front_right" tendon="damper_front_right"/>
    <tendonpos name="extension_rear_left" tendon="damper_rear_left"/>
    <tendonpos name="extension_rear_right" tendon="damper_rear_right"/>
    <tendonpos name="level_rear_left" tendon="level_rear_left"/>
    <tendonpos name="bellows_extension_rear_left" tendon="bellows_rear_left"/>
    <tendonpos name="bellows_extension_rear_right" tendon="bellows_rear_right"/>
    <tendonpos name="wheel_front_left" tendon="tyre_front_left"/>
    <tendonpos name="wheel_front_right" tendon="tyre_front_right"/>
    <tendonpos name="wheel_rear_left" tendon="tyre_rear_left"/>
    <tendonpos name="wheel_rear_right" tendon="tyre_rear_right"/>
    <tendonvel name="damper_velocity_front_left" tendon="damper_front_left"/>
    <tendonvel name="damper_velocity_front_right" tendon="damper_front_right"/>
    <tendonvel name="damper_velocity_rear_left" tendon="damper_rear_left"/>
    <tendonvel name="damper_velocity_rear_right" tendon="damper_rear_right"/>
    <!-- Forces [N] along each tendon (sum of its actuators). -->
    <tendonactuatorfrc name="tyre_force_front_left" tendon="tyre_front_left"/>
    <tendonactuatorfrc name="tyre_force_front_right" tendon="tyre_front_right"/>
    <tendonactuatorfrc name="tyre_force_rear_left" tendon="tyre_rear_left"/>
    <tendonactuatorfrc name="tyre_force_rear_right" tendon="tyre_rear_right"/>
    <tendonactuatorfrc name="damper_force_front_left" tendon="damper_front_left"/>
    <tendonactuatorfrc name="damper_force_front_right" tendon="damper_front_right"/>
    <tendonactuatorfrc name="damper_force_rear_left" tendon="damper_rear_left"/>
    <tendonactuatorfrc name="damper_force_rear_right" tendon="damper_rear_right"/>
    <tendonactuatorfrc name="bumpstop_force_front_left" tendon="bumpstop_front_left"/>
    <tendonactuatorfrc name="bumpstop_force_front_right" tendon="bumpstop_front_right"/>
    <tendonactuatorfrc name="bumpstop_force_rear_left" tendon="bumpstop_rear_left"/>
    <tendonactuatorfrc name="bumpstop_force_rear_right" tendon="bumpstop_rear_right"/>
    <tendonactuatorfrc name="spring_force_front_left" tendon="spring_front_left"/>
    <tendonactuatorfrc name="spring_force_front_right" tendon="spring_front_right"/>
    <tendonactuatorfrc name="bellows_force_rear_left" tendon="bellows_rear_left"/>
    <tendonactuatorfrc name="bellows_force_rear_right" tendon="bellows_rear_right"/>
    <!-- Accelerations without gravity [m/s^2, rad/s^2], world frame. -->
    <framelinacc name="acc_chassis" objtype="site" objname="cm_chassis"/>
    <frameangacc name="angacc_chassis" objtype="site" objname="cm_chassis"/>
    <framelinacc name="acc_seat_driver" objtype="site" objname="seat_driver"/>
    <framelinacc name="acc_axle_front" objtype="site" objname="cm_axle_front"/>
    <framelinacc name="acc_axle_rear" objtype="site" objname="cm_axle_rear"/>
  </sensor>

  <keyframe>
    <!-- Static ride height: rear at design height (bellows charge act = 1.993 holds it), front leaf at
         its design load, tyres at static deflection, so qpos = 0 for this preset. -->
    <key name="static" qpos="9.1740335e-18 -3.2774584e-18 0 0 0 0 0" act="1.99265745 1.99265745 1.99265745 1.99265745 1.99265745 1.99265745 1.99265745 1.99265745 1.99265745 1.99265745 1.99265745 1.99265745 1.99265745 1.99265745 1.99265745 1.99265745 1.99265745 1.99265745 1.99265745 1.99265745 1.99265745 1.99265745 1.99265745 1.99265745 1.99265745 1.99265745"/>
  </keyframe>
</mujoco>
