#pragma once
// Options of `mrio-window` (the MRIO EKF front end + the Ceres sliding-window back end).
// Kept free of Ceres so the factory and the config loader do not see it.
#include <string>

#include "mrio/core/options_visitor.h"
#include "mrio/estimators/mrio_ekf/mrio_ekf.h"

namespace mrio {

struct WindowOptions {
  /// The front end: its states are the initial guesses of new slots and its output is the
  /// real-time estimate. Its Stage I noise densities are the window's IMU model (one IMU model).
  MrioEkfOptions front_end;
  double window_s = 2.5;  ///< [s] span of the window (oldest to newest slot)
  /// [m/s^2/s/sqrt(s)] > 0: each slot also holds the accelerometer bias's rate, and the rate walks
  /// by this. A cold unit's bias settles by tenths of m/s^2 over minutes: a ramp whose slope
  /// (~2e-3 m/s^2/s) changes over a few hundred seconds, 2e-3 / sqrt(300) ~ 1e-4. A ramp is
  /// predictable, so the bias keeps what a turn told it about tilt for longer than a random walk
  /// loose enough to follow the ramp would. 0: no rate state (the bias walks by accel_bias_walk,
  /// which then wants to be looser: the earlier default without the rate was 6e-3).
  double accel_bias_rate_walk = 1e-4;
  double accel_bias_rate_init_sigma = 5e-3;  ///< [m/s^2/s] start prior on the rate
  /// [m/s^3/sqrt(Hz)] accelerometer bias walk of the window (<= 0: the front end's); with the rate
  /// state, the walk on top of the ramp. Measured on 20 simulated runs (mean 3D ATE / RTE / accel bias
  /// error after the first minute), rate state 1e-4 with walk 2e-3 against no rate and walk 6e-3:
  /// Pixhawk loops 0.188 / 0.53 % / 0.035 -> 0.177 / 0.43 % / 0.026, Pixhawk slopes 0.384 / 0.58 % /
  /// 0.070 -> 0.377 / 0.52 % / 0.068, VN-100 loops 0.118 / 0.35 % / 0.017 -> 0.106 / 0.35 % / 0.014,
  /// VN-100 slopes 0.269 / 0.48 % / 0.041 -> 0.269 / 0.50 % / 0.052 (the VN-100 compensates its own
  /// temperature: no ramp to follow). Mean 2D unchanged.
  double accel_bias_walk = 2e-3;
  /// [rad/s^2/sqrt(Hz)] gyro bias walk of the window (<= 0: the front end's). The window sees the
  /// bias through its lever-armed Doppler rows (weakly), so it keeps a looser walk than the front
  /// end's 5e-6. 2e-5 until session 18; with the tighter gyro noise since, 1e-5 lowered the mean 2D
  /// of the six simulated groups from 0.159 to 0.153 m (MRIO's slopes by 0.016-0.021 m, the rest
  /// within 0.004 m), the gyro bias error on four of them (Pixhawk loops 0.0034 -> 0.0031 deg/s) and
  /// the accelerometer bias error on four (one unchanged); 5e-6 was better on MRIO's slopes only.
  double gyro_bias_walk = 1e-5;
  /// Where the four directions nothing observes (global position and yaw) are held.
  /// first_slot: the run's first slot is anchored (the front end's init_yaw_sigma, 1 mm) and the
  /// marginalisation carries the anchor forward, with its correlations: a standstill that corrects
  /// the gyro bias then also corrects the heading drifted since, as an EKF does.
  /// oldest_slot: each solve holds the oldest slot stiffly; the prior carries no position or yaw.
  std::string gauge = "first_slot";
  /// first_slot: [m] when the prior holds the oldest slot's position relative to the first slot worse
  /// than this, or by directions near its eigenvalue floor, it holds the oldest slot's position
  /// instead (marginalization.h: PositionAnchor); heading, biases and their correlations stay.
  /// Without it a 38 min simulated drive with stops 12 min apart ended 171 m off (RTE 18.7 %: the
  /// solves turned the heading by 10-50 deg at once), with it 78 m (0.86 %), the front end 93 m.
  /// On the simulated loops and slope runs it never acts. <= 0: only the floor test. With a
  /// barometer only the plan position is re-anchored: the height is observed.
  double reanchor_position_sigma = 4.0;
  int solve_every_slots = 8;  ///< solve once this many new slots have arrived (~0.8 s at 10 Hz)
  // Doppler residuals
  double doppler_sigma = 0.1;          ///< [m/s] per point: Doppler noise plus angle noise times speed
  std::string robust_loss = "cauchy";  ///< none | huber | cauchy, per point
  double robust_scale = 2.0;           ///< in sigmas
  /// [m/s] points this far from the front end's prediction are dropped. ~3 sigma of a point's
  /// Doppler at ground-robot speeds (noise, bin, angle noise x speed). Against 0.5 (the Cauchy loss
  /// alone for what lies between): mean 2D on 20 simulated runs 0.202 -> 0.185 m, closed-loop 2D on
  /// the shared handheld recording 0.154 -> 0.087 m. Raise it for platforms much faster than 1 m/s.
  double doppler_gate = 0.2;
  /// per_point: one robust row per point (exact robust cost); compressed: a slot's rows reduced to
  /// six with robust weights refreshed at every solve (IRLS; same minimiser, ~10x fewer rows).
  std::string doppler_factor = "compressed";
  /// Binned Doppler values are always treated as intervals (the front end's doppler_bin_sigma).
  /// errors_in_variables also corrects the normal equations for the directions' angle noise (its
  /// azimuth_sigma, elevation_sigma). Off by default: the correction needs the true angle noise and
  /// enough spread of directions; with 5 deg elevation noise it over-corrected (the window read the
  /// radar speed 0.1-0.2 % faster than without it, and a lone 45-deg-tilted radar's ego-velocity
  /// swung from -4.5 % to +6 %); on 20 simulated runs turning it off lowered the mean 2D in every group
  /// (mean 0.229 -> 0.202 m; VN-100 slopes 0.304 -> 0.254 m).
  bool errors_in_variables = false;
  /// [rad] about the radar's own axes (x boresight, y, z): any > 0 and each radar's rotation is
  /// calibrated online, a block of its own that outlives the slots (the marginalisation prior carries
  /// it beside the next slot's blocks), with this start prior around the configured extrinsic
  /// (SlidingWindow::radarRotation); an axis at 0 is held at the configured one. A radar pitched by a
  /// degree or two reads the forward speed partly as climb, which the window otherwise settles by
  /// tilting the body. All 0 (the default): the configured extrinsics are taken as exact. Off by
  /// default because a radar's velocity from directions with ~5 deg elevation noise is biased, and a
  /// free rotation lets that bias through: on MRIO's simulated six-radar runs with exact extrinsics,
  /// 1 deg on every axis took the RTE from 0.15-0.29 % to 0.43-0.51 % (estimators/README.md, session 24).
  Eigen::Vector3d radar_rotation_sigma = Eigen::Vector3d::Zero();
  // Other terms
  /// [rad] AHRS roll/pitch per slot (<= 0: not used). An AHRS's tilt error is correlated over its
  /// own filter's time constant (tens of seconds), so per-slot rows must not add up to more trust
  /// than its accuracy: 0.5 deg x sqrt(10 slots/s x 20 s) = 0.12 rad. With the front end's 0.05 the
  /// window trusted the AHRS to ~0.2 deg and inherited its error: on 20 simulated runs its 3D ATE
  /// went 0.212 -> 0.188 m (Pixhawk loops), 0.435 -> 0.384 (slopes), 0.232 -> 0.118 (VN-100 loops),
  /// 0.318 -> 0.269 (VN-100 slopes), mean 2D unchanged.
  double ahrs_tilt_sigma = 0.12;
  double zero_velocity_sigma = 0.01;  ///< [m/s] while the front end reports a standstill
  double zero_rate_sigma = 0.002;     ///< [rad/s] per IMU sample, standstill gyro-bias measurement
  // Solver
  std::string linear_solver = "auto";  ///< dense_normal_cholesky | sparse_normal_cholesky | auto
  int sparse_above_slots = 8;          ///< auto: sparse Cholesky (SuiteSparse) for longer windows
  /// The sparse Cholesky's library: suite_sparse (CHOLMOD) | eigen_sparse (Eigen's simplicial LDLT,
  /// when Ceres has it) | auto. The radar-rotation blocks tie every slot of the window together,
  /// CHOLMOD then factorises supernodally, and on a six-radar Pixhawk loop the fixed-lag window ran at
  /// 100x real time with it against 136x with Eigen's; without them both ran at 233x. auto: Eigen's for
  /// the fixed-lag window with calibrated radar rotations, CHOLMOD otherwise and for mrio-batch's
  /// whole-run problem (what a supernodal factorisation is for).
  std::string sparse_library = "auto";
  /// Ceres' first trust-region radius (its default: 1e4). Each solve starts at the previous
  /// solve's answer plus the front end's guesses for the new slots, so near its minimum, where
  /// Gauss-Newton steps are right at once; Levenberg-Marquardt still shrinks the radius after a step
  /// that fails. From the default radius it spent its iterations growing it: on the demo loop
  /// (uncapped) 7.8 -> 1.4 iterations per solve and median solve 5.9 -> 1.9 ms, same trajectory.
  double initial_trust_region_radius = 1e8;
  /// Caps; solves now converge well inside them (the run note counts those that did not).
  int max_iterations = 10;
  double max_solve_time_s = 0.02;
  /// [s] > 0: the smoothed output stays continuous. Each solve also corrects the oldest slot still
  /// in the window, whose predecessors have already been handed out, which would put a step of that
  /// correction into the output (millimetres, but systematic: on a Pixhawk loop the oldest slot was
  /// pushed up by 0.12 m over 40 s of turns). The output takes the step out and lets the offset
  /// decay over this time, so relative motion comes from the smoother's increments and the absolute
  /// position returns to the smoother's estimate. With a barometer, height corrections are not
  /// blended (they are absolute: blended, the shared handheld bag ended 0.54 m off in 3D, not 0.19).
  /// 0: each slot as the solve that hands it out says.
  double output_blend_s = 60.0;
  /// [s] a slot's smoothed output waits this long after it left the window, its state following the
  /// later solves through the conditional its marginalisation left (SlidingWindow::TrailSlot: a
  /// Rauch-Tung-Striebel pass, linear in the slots waiting, no re-solve). What comes later still
  /// tells about a slot (a bias ramp seen over a minute, a heading a standstill settles): on the 31
  /// simulated runs the mean RTE went 0.22-0.47 % at 0 to 0.15-0.29 % at 120 s, near the whole-run
  /// batch, with 60 s at 0.16-0.35 % and 180 s no better than 120. The price is latency of the
  /// smoothed output only (the real-time output is the front end's), memory for the waiting slots'
  /// states, and a pass every 2 s (demo loop: 3 ms each, 2.7 % of the window's time). 0: each slot
  /// as it leaves the window (smoothed output window_s late).
  double output_lag_s = 120.0;
  double reintegrate_accel_bias = 0.05;  ///< [m/s^2] re-integrate when the bias moved this far
  double reintegrate_gyro_bias = 0.002;  ///< [rad/s]
  double marginalization_eps = 1e-10;    ///< relative eigenvalue floor of the prior
  /// `mrio-batch` (set by the factory, not a config key): offline, after the run every slot goes into
  /// one problem (sparse Cholesky), initialised from the fixed-lag smoother, and the smoothed output
  /// comes from that. No streamed corrections: the fixed-lag output's jumps at solve boundaries are gone.
  bool batch = false;
  int batch_max_iterations = 20;
  double batch_max_solve_time_s = 120.0;
  std::string validate() const;
};
void visitOptions(OptionsVisitor& v, WindowOptions& o);

}  // namespace mrio
